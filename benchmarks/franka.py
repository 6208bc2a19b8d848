"""Franka backend benchmark: pbd's 1 kHz loop against the bare pylibfranka loop, one run.

Both loops drive the same franky-sim server (libfranka's protocol, MuJoCo) on
a free loopback address, taking turns (``--rounds`` of each, alternating, so a
spell of machine noise falls on both), each in a process of its own:

- ``bare``: ``start_joint_velocity_control``, then ``readOnce`` / ``writeOnce``
  of a small sinusoidal joint velocity and nothing else (the peer);
- ``pbd``: the franka backend's link process answering with the commands its
  control-law process computes (shared arm controller: PID + QP IK + safety
  filter, the jerk-limited filter), the state published to shared memory,
  following pose goals that alternate between two points 0.2 m apart;
- ``bare_spinning``: the bare loop again, busy-waiting after each answer for as
  long as pbd's median cycle took beyond the bare loop's in that round: a loop
  that costs the CPU what pbd's costs and computes nothing. On a shared virtual
  machine the stalls that make a loop miss land in proportion to its CPU time; this
  peer tells that apart from anything pbd's cycle does.

Per loop: the cycle period as the client sees it (wall time between two
``readOnce`` returns: median, p99, max), the time to answer the robot
(``answer``: ``readOnce``'s return to ``writeOnce``'s), the client's whole work
in the cycle (``step``: to the end of the link's cycle, which publishes the state
and wakes the law after the answer; the bare loop's ends with its answer, the
spinning peer's with its spin), pbd's control step (``law_step``: the law's
computation of one command, in its own process) and the cycles the link answered
with a braking step of its own because the law's command was not there in time
(``braking_steps``), and
the share of cycles that missed the 1 ms deadline (the robot's time advanced
by more than one cycle between two commands). In the link process the step is
several times the same code's time in a tight loop (the process sleeps in
``readOnce`` every cycle and wakes to cold caches). The simulator runs slower than
real time on a shared machine, so the period is the server's; compare the
loops, measured side by side. The whole run holds a CPU latency request
(:func:`pbd.control.realtime.low_cpu_latency`, which the link process also holds
on a real cell), so every loop wakes on CPUs kept out of deep idle; without it
(``machine.low_cpu_latency`` false: no write access to the device) all sleep in
``readOnce`` into deep idle alike. Prints one JSON object (``--json`` accepted);
results also go to ``benchmarks/results/franka.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results" / "franka.json"
sys.path.insert(0, str(ROOT / "tests" / "cell" / "franka"))


def stats_us(values: np.ndarray) -> dict[str, float]:
    v = np.asarray(values) * 1e6
    return {
        "median_us": round(float(np.median(v)), 1),
        "p99_us": round(float(np.percentile(v, 99)), 1),
        "max_us": round(float(np.max(v)), 1),
    }


def missed_share(gaps: np.ndarray) -> float:
    """Share of cycles whose robot time advanced by more than one cycle (the first has
    no predecessor)."""
    return float(np.mean(gaps[1:] > 1.5e-3))


def summary(rounds: list[np.ndarray]) -> dict[str, object]:
    """Figures over every round's cycles (rows: wall time, robot gap, answer, step)."""
    answer, step = (np.concatenate([r[:, i] for r in rounds]) for i in (2, 3))
    periods = np.concatenate([np.diff(r[:, 0]) for r in rounds])
    return {
        "cycles": len(step),
        "period": stats_us(periods),
        "answer": stats_us(answer),
        "step": stats_us(step),
        "missed_deadline_share": round(
            sum(missed_share(r[:, 1]) * (len(r) - 1) for r in rounds)
            / sum(len(r) - 1 for r in rounds),
            5,
        ),
        "missed_deadline_share_per_round": [round(missed_share(r[:, 1]), 5) for r in rounds],
        "missed_deadlines": int(sum(np.sum(r[1:, 1] > 1.5e-3) for r in rounds)),
    }


def law_summary(rounds: list[np.ndarray]) -> dict[str, object]:
    """The law's compute time per command sent, and the braking steps sent instead (the
    law's command was late; the recording starts once the motion runs)."""
    law = np.concatenate([r[:, 4] for r in rounds])
    return {"law_step": stats_us(law[~np.isnan(law)]), "braking_steps": int(np.isnan(law).sum())}


def bare_loop(host: str, seconds: float, spin_s: float = 0.0) -> np.ndarray:
    """The peer: pylibfranka's joint-velocity loop with no pbd computation (and, with
    ``spin_s``, a busy wait of that long after each answer)."""
    import pylibfranka as pf

    robot = pf.Robot(host, pf.RealtimeConfig.kIgnore)
    ctrl = robot.start_joint_velocity_control(pf.ControllerMode.JointImpedance)
    cycles = int(seconds * 1000)
    wall, gaps, answer, step = (np.zeros(cycles) for _ in range(4))
    for k in range(cycles):
        _, duration = ctrl.readOnce()
        t0 = time.perf_counter()
        v = [0.0] * 7
        v[0] = 0.1 * np.sin(np.pi * k / cycles) ** 2  # starts and ends at rest
        out = pf.JointVelocities(v)
        out.motion_finished = k == cycles - 1
        ctrl.writeOnce(out)
        answered = time.perf_counter()
        while time.perf_counter() - answered < spin_s:
            pass
        wall[k], gaps[k] = t0, duration.to_sec()
        answer[k], step[k] = answered - t0, time.perf_counter() - t0
    return np.column_stack([wall, gaps, answer, step])


def pbd_loop(host: str, seconds: float) -> np.ndarray:
    from franky_rig import open_franka_cell

    from pbd.cell.interfaces import PoseGoal
    from pbd.geometry import transform

    cell = open_franka_cell(host, gripper=False)
    try:
        down = np.diag([1.0, -1.0, -1.0])
        start, other = (transform(down, (0.45, y, 0.35)) for y in (-0.1, 0.1))
        cell.clock.wait(0.01)  # the clock moves once the motion runs (franky-sim may take
        cell.arm.record_commands(True)  # most of a second to start one)
        t_end = cell.clock.now() + seconds
        k = 0
        while cell.clock.now() < t_end:
            cell.arm.set_goal(PoseGoal(other if k % 2 == 0 else start))
            cell.clock.wait(min(2.0, max(0.01, t_end - cell.clock.now())))
            k += 1
        timing = cell.arm.recorded_timing()
    finally:
        cell.close()
    return timing


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="robot time per loop and round")
    parser.add_argument("--rounds", type=int, default=3, help="turns of each loop (alternating)")
    parser.add_argument("--json", action="store_true", help="(JSON is always printed)")
    parser.add_argument("--bare", nargs=3, metavar=("HOST", "OUT", "SPIN"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.bare:
        np.save(args.bare[1], bare_loop(args.bare[0], args.seconds, float(args.bare[2])))
        return
    from franky_rig import FrankySim

    from pbd.control.realtime import low_cpu_latency

    bare_rounds, pbd_rounds, spinning_rounds, spins = [], [], [], []
    with low_cpu_latency() as low_latency, FrankySim() as sim, tempfile.TemporaryDirectory() as tmp:

        def bare_run(spin_s: float) -> np.ndarray:
            out = f"{tmp}/bare.npy"
            command = [sys.executable, __file__, "--bare", sim.host, out, str(spin_s)]
            subprocess.run([*command, "--seconds", str(args.seconds)], check=True)
            return np.load(out)

        for k in range(args.rounds):
            bare_rounds.append(bare_run(0.0))
            pbd_rounds.append(pbd_loop(sim.host, args.seconds))
            spin = float(np.median(pbd_rounds[-1][:, 3]) - np.median(bare_rounds[-1][:, 3]))
            spins.append(max(spin, 0.0))
            spinning_rounds.append(bare_run(spins[-1]))
            print(f"round {k + 1}/{args.rounds} done", file=sys.stderr, flush=True)
    bare, pbd = summary(bare_rounds), summary(pbd_rounds) | law_summary(pbd_rounds)
    spinning = summary(spinning_rounds) | {"spin_us_per_round": [round(v * 1e6, 1) for v in spins]}
    result = {
        "benchmark": "franka",
        "machine": {
            "python": platform.python_version(),
            "cpus": os.cpu_count(),
            "low_cpu_latency": low_latency,
        },
        "robot_seconds": args.seconds,
        "rounds": args.rounds,
        "bare": bare,
        "pbd": pbd,
        "bare_spinning": spinning,
        "pbd_adds_to_median_period_us": round(
            pbd["period"]["median_us"] - bare["period"]["median_us"], 1
        ),
        # what the robot waits for beyond the bare loop's answer, and pbd's own CPU per
        # cycle beyond the bare loop's: less bound to the simulator's speed than the
        # period, which the server sets
        "pbd_adds_to_median_answer_us": round(
            pbd["answer"]["median_us"] - bare["answer"]["median_us"], 1
        ),
        "pbd_adds_to_median_step_us": round(
            pbd["step"]["median_us"] - bare["step"]["median_us"], 1
        ),
        "bars": {"adds_at_most_us": 100.0, "misses_no_more_than_bare": True},
    }
    result["meets_bars"] = bool(
        result["pbd_adds_to_median_period_us"] <= 100.0
        and pbd["missed_deadline_share"] <= bare["missed_deadline_share"]
    )
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=1) + "\n", encoding="utf-8")
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
