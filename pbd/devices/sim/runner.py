"""Build and run a simulator by name, for ``pbd devices simulate`` and the benchmarks."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

from pbd.devices.robotiq import MODELS
from pbd.devices.sim.haptic import HapticSimulator
from pbd.devices.sim.robotiq import RobotiqSimulator, SimObject
from pbd.devices.sim.server import ServedFirmware
from pbd.devices.sim.tactile import TactileSimulator

KINDS = ("tactile", "haptic", "gripper")


def make_simulator(
    kind: str,
    *,
    force_n: float = 0.0,
    force_hz: float = 0.0,
    model: str = "2F-85",
    object_width_m: float | None = None,
    seed: int = 0,
) -> ServedFirmware:
    """A simulator of ``kind``; the tactile one feels ``force_n`` (a sine at ``force_hz``)."""
    if kind == "tactile":
        t0 = time.monotonic()

        def force() -> float:
            if force_hz <= 0.0:
                return force_n
            phase = 2 * math.pi * force_hz * (time.monotonic() - t0)
            return force_n * 0.5 * (1.0 - math.cos(phase))

        return TactileSimulator(force, seed=seed)
    if kind == "haptic":
        return HapticSimulator()
    if kind == "gripper":
        if model not in MODELS:
            raise ValueError(f"unknown gripper model {model!r}; known: {sorted(MODELS)}")
        sim = RobotiqSimulator(MODELS[model])
        if object_width_m is not None:
            sim.set_object(SimObject(object_width_m))
        return sim
    raise ValueError(f"unknown simulator {kind!r}; choose one of {', '.join(KINDS)}")


def run_simulator(
    sim: ServedFirmware,
    where: str,
    *,
    seconds: float | None = None,
    on_ready: Callable[[str], None] | None = None,
    stop: threading.Event | None = None,
) -> None:
    """Serve ``sim`` at ``where`` until ``seconds`` pass or ``stop`` is set."""
    stop = stop or threading.Event()
    url = sim.serve(where)
    try:
        if on_ready is not None:
            on_ready(url)
        stop.wait(seconds)
    finally:
        sim.stop()
