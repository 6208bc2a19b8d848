"""Wake-up benchmark: one arm-controller step right after the loop slept, three ways.

A 1 kHz loop that blocks between cycles (the Franka link sleeps in libfranka's
``readOnce``) runs its step on a CPU that idled. Measured, interleaved in blocks
of 1000 steps so all three see the same machine:

- ``after_sleep``: ``time.sleep(1 ms)``, then the step (the CPU may enter deep idle);
- ``after_sleep_low_latency``: the same while holding the CPU latency request of
  :func:`pbd.control.realtime.low_cpu_latency` (what the link process holds);
- ``after_busy_wait``: a 1 ms busy wait, then the step (the CPU never idles: the
  peer, the step's cost on a warm CPU).

The step is :meth:`pbd.cell.arm_control.ArmController.step` on the example Panda
following a pose goal (PID, safety filter, QP IK), BLAS on one thread. Prints one
JSON object (``--json`` accepted); results also go to
``benchmarks/results/wake_latency.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from pbd.cell.arm_control import ArmController
from pbd.cell.interfaces import PoseGoal
from pbd.control import RobotModel
from pbd.control.realtime import low_cpu_latency, single_threaded_blas
from pbd.control.safety import SafetyLimits
from pbd.geometry import transform

RESULTS = Path(__file__).resolve().parent / "results" / "wake_latency.json"
PAUSE_S = 0.001
BLOCK = 1000
"""Steps per condition in a row: the request is opened and closed once per block."""


def busy_wait(seconds: float) -> None:
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000, help="steps per condition")
    parser.add_argument("--json", action="store_true", help="(JSON is always printed)")
    args = parser.parse_args()
    model = RobotModel.builtin("panda")
    q, dq = model.home.copy(), np.zeros(model.nq)
    box = SafetyLimits(workspace_min=(-2.0, -2.0, -1.0), workspace_max=(2.0, 2.0, 2.0))
    controller = ArmController(model, np.eye(4), box, lambda: (q, dq))
    controller.set_goal(PoseGoal(transform(np.diag([1.0, -1.0, -1.0]), (0.45, 0.1, 0.35))))
    times: dict[str, list[float]] = {
        "after_sleep": [], "after_sleep_low_latency": [], "after_busy_wait": [],
    }  # fmt: skip
    held = False

    def block(name: str, pause) -> None:
        for _ in range(BLOCK):
            pause(PAUSE_S)
            t0 = time.perf_counter()
            controller.step(q, dq, 0.001)  # the same state every time: the same work
            times[name].append(time.perf_counter() - t0)

    with single_threaded_blas():
        for _ in range(max(1, args.steps // BLOCK)):
            block("after_sleep", time.sleep)
            with low_cpu_latency() as held:
                block("after_sleep_low_latency", time.sleep)
            block("after_busy_wait", busy_wait)
    result = {
        "benchmark": "wake_latency",
        "machine": {
            "python": platform.python_version(),
            "cpus": os.cpu_count(),
            "load_average_1min": round(os.getloadavg()[0], 2),
            "low_cpu_latency_held": held,
        },
        "pause_s": PAUSE_S,
        **{
            name: {
                "steps": len(v),
                "median_us": round(float(np.median(v)) * 1e6, 1),
                "p90_us": round(float(np.percentile(v, 90)) * 1e6, 1),
            }
            for name, v in times.items()
        },
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=1) + "\n", encoding="utf-8")
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
