"""Shared helpers of the device tests (unique module name: test dirs have no __init__)."""

from __future__ import annotations

import time
from collections.abc import Callable


def wait_for(
    predicate: Callable[[], bool], timeout_s: float = 3.0, what: str = "condition"
) -> None:
    """Poll ``predicate`` until true; fail the test with ``what`` otherwise."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.005)


def halt_and_drain(sim, sensor, timeout_s: float = 3.0) -> None:
    """Stop the simulated stream at the device, then wait until the driver saw its last seq."""
    with sim.lock:
        sim.streaming = False
        last = sim.seq
    wait_for(
        lambda: sensor.stats.frames + sensor.stats.drops >= last,
        timeout_s,
        f"driver to account for seq {last}",
    )
