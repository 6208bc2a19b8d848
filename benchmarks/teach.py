"""Teach benchmark: what teleoperation, a teaching tick and the recorder cost; re-latch jumps.

- ``teleop_update``: one :class:`Teleoperator` update (clutch mapping, jump
  check, box clamp, multiplexer with its dual-gain PID, reference integration,
  ``arm.track``) on a moving controller; the peer, measured in the same loop:
  the bare ``ControlMultiplexer.update`` it contains.
- ``session_tick``: one :class:`TeachSession` tick at 100 Hz (input, buttons,
  teleoperation, the cell's 5 control steps, perception at 5 Hz, listeners);
  the peer: ``SimCell.advance`` of the same period alone (the simulation's
  own cost), so the teaching overhead is the difference; then the same
  ticks with a :class:`Recorder` attached (every stream of the rosbag2
  recording: joints, TCP, /tf, gripper, detections and JPEG camera frames at
  5 Hz), so the recording overhead is that difference.
- ``recorder``: writing one ``/joint_states`` message (ROS 2 CDR) and its
  peer, the same content as JSON (what a JSON channel would cost).
- ``relatch``: 50 pause -> move the controller 0.1-0.3 m away -> resume cycles:
  the largest TCP displacement in the 0.5 s after each resume (the bar: 1 mm,
  0.01 rad).

    python benchmarks/teach.py --json

prints one JSON object and writes it to benchmarks/results/teach.json.
BLAS runs on one thread (as the CLI runs it).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pbd import geometry  # noqa: E402
from pbd.bt.engine import load_cell  # noqa: E402
from pbd.cell.registry import open_cell  # noqa: E402
from pbd.control.realtime import single_threaded_blas  # noqa: E402
from pbd.teach.keyboard import BUTTON_KEYS, SPEED_LEVELS, KeyboardSource  # noqa: E402
from pbd.teach.recorder import Recorder  # noqa: E402
from pbd.teach.session import TeachSession  # noqa: E402
from pbd.teach.sources import TeleopSample  # noqa: E402
from pbd.teach.teleop import SOURCE, Teleoperator  # noqa: E402

CELL = ROOT / "examples" / "cells" / "sim_panda.json"
DT = 0.01


def _us(values_s) -> dict:
    v = np.asarray(values_s, dtype=np.float64) * 1e6
    return {
        "median_us": round(float(np.median(v)), 2),
        "p99_us": round(float(np.percentile(v, 99)), 2),
        "max_us": round(float(v.max()), 2),
        "n": int(v.size),
    }


def _cell():
    cell_file, objects, _ = load_cell(CELL)
    return open_cell(cell_file, objects, CELL.parent), objects


def _circle(t: float) -> np.ndarray:
    d = np.eye(4)
    d[:3, 3] = (0.05 * np.sin(t), 0.05 * (1 - np.cos(t)), 0.02 * np.sin(2 * t))
    d[:3, :3] = geometry.axis_angle((0, 0, 1), 0.2 * np.sin(t))
    return d


def bench_teleop(n: int) -> dict:
    cell, _ = _cell()
    try:
        tel = Teleoperator(cell.arm)
        mux_times, tel_times = [], []
        for k in range(n):
            now = k * DT
            sample = TeleopSample(_circle(now), frozenset(), True, now)
            t0 = time.perf_counter()
            tel.feed(sample, now)
            tel.step(now, DT)
            t1 = time.perf_counter()
            tel.mux.submit_pose(SOURCE, tel.target, now)
            t2 = time.perf_counter()
            tel.mux.update(now, tel.reference, DT)
            t3 = time.perf_counter()
            tel_times.append(t1 - t0)
            mux_times.append(t3 - t2)
        return {
            "teleop_update": _us(tel_times),
            "peer_multiplexer_update": _us(mux_times),
            "ratio_median": round(float(np.median(tel_times) / np.median(mux_times)), 2),
        }
    finally:
        cell.close()


class _Circle:
    def __init__(self, clock) -> None:
        self.clock = clock

    def read(self) -> TeleopSample:
        t = self.clock()
        return TeleopSample(_circle(t), frozenset(), True, t)


def bench_session(n: int) -> dict:
    cell, objects = _cell()
    try:
        session = TeachSession(cell, objects, _Circle(cell.clock.now))
        ticks, advances = [], []
        for _ in range(n):
            t0 = time.perf_counter()
            session.tick()
            t1 = time.perf_counter()
            ticks.append(t1 - t0)
        for _ in range(n):
            t0 = time.perf_counter()
            cell.clock.wait(DT)
            advances.append(time.perf_counter() - t0)
        recorded = []
        with tempfile.TemporaryDirectory() as tmp:
            rec = Recorder(Path(tmp) / "session.mcap")
            rec.attach(session)
            for _ in range(n):
                t0 = time.perf_counter()
                session.tick()
                recorded.append(time.perf_counter() - t0)
            rec.close()
        return {
            "session_tick": _us(ticks),
            "peer_cell_advance": _us(advances),
            "teaching_overhead_median_us": round(
                float(np.median(ticks) - np.median(advances)) * 1e6, 2
            ),
            "realtime_factor_median": round(DT / float(np.median(ticks)), 1),
            "session_tick_recorded": _us(recorded),
            "recording_overhead_median_us": round(
                float(np.median(recorded) - np.median(ticks)) * 1e6, 2
            ),
        }
    finally:
        cell.close()


def bench_recorder(n: int) -> dict:
    names = [f"panda_joint{i}" for i in range(1, 8)]
    q = np.linspace(-1, 1, 7)
    with tempfile.TemporaryDirectory() as tmp:
        rec = Recorder(Path(tmp) / "b.mcap")
        cdr, js = [], []
        for k in range(n):
            t0 = time.perf_counter()
            rec.write_joints(k * 0.01, names, q, q)
            t1 = time.perf_counter()
            json.dumps({"name": names, "position": q.tolist(), "velocity": q.tolist()}).encode()
            t2 = time.perf_counter()
            cdr.append(t1 - t0)
            js.append(t2 - t1)
        rec.close()
        size = (Path(tmp) / "b.mcap").stat().st_size
    return {
        "joint_state_cdr_write": _us(cdr),
        "peer_json_encode_only": _us(js),
        "bytes_per_message": round(size / n, 1),
    }


def bench_relatch(cycles: int) -> dict:
    cell, _ = _cell()
    rng = np.random.default_rng(0)
    try:
        tel = Teleoperator(cell.arm)
        device = np.eye(4)
        worst_m = worst_rad = 0.0

        def run(seconds, engaged, dev):
            for _ in range(round(seconds / DT)):
                now = cell.clock.now()
                tel.feed(TeleopSample(dev, frozenset(), engaged, now), now)
                tel.step(now, DT)
                cell.clock.wait(DT)

        run(0.2, True, device)
        for _ in range(cycles):
            run(0.3, False, device)
            rest = cell.arm.tcp_pose()
            direction = rng.normal(size=3)
            device = device.copy()
            device[:3, 3] += direction / np.linalg.norm(direction) * rng.uniform(0.1, 0.3)
            device[:3, :3] = geometry.axis_angle(rng.normal(size=3), 0.5) @ device[:3, :3]
            for _ in range(50):
                now = cell.clock.now()
                tel.feed(TeleopSample(device, frozenset(), True, now), now)
                tel.step(now, DT)
                cell.clock.wait(DT)
                pose = cell.arm.tcp_pose()
                worst_m = max(worst_m, float(np.linalg.norm(pose[:3, 3] - rest[:3, 3])))
                worst_rad = max(worst_rad, geometry.rotation_angle(pose[:3, :3], rest[:3, :3]))
        return {
            "cycles": cycles,
            "max_jump_mm": round(worst_m * 1000, 4),
            "max_jump_rad": round(worst_rad, 6),
            "bar_mm": 1.0,
            "bar_rad": 0.01,
        }
    finally:
        cell.close()


def _scratch_session(tmp: Path):
    """A session on a copy of the examples, the tray's grasp and places left out."""
    from tests.teach.helpers import copy_examples, sim_cell

    examples = copy_examples(tmp)
    cell, objects = sim_cell(examples)
    objects = {
        **objects,
        "wafer_tray": objects["wafer_tray"].model_copy(update={"grasp": None, "place_on": {}}),
    }
    keyboard = KeyboardSource(cell.clock.now)
    session = TeachSession(cell, objects, keyboard, library=examples / "objects" / "trays.json")
    end = cell.clock.now() + 0.5
    while cell.clock.now() < end:  # the first looks
        session.tick()
    return examples, cell, keyboard, session


def _jog_presses(keyboard: KeyboardSource, delta: np.ndarray, yaw: float) -> list[str]:
    """The keys a person presses to jog by ``delta`` (m, world) and ``yaw`` (rad) with
    the step levels: the coarsest step that fits first, a level key per change."""
    keys: list[str] = []
    level = keyboard.speed_level
    moves = [(delta[i], ("w", "a", "r")[i], ("s", "d", "f")[i], 0) for i in range(3)]
    moves.append((yaw, "j", "l", 1))
    for amount, plus, minus, kind in moves:
        remaining = float(amount)
        for target in range(len(SPEED_LEVELS) - 1, -1, -1):
            step = SPEED_LEVELS[target][kind]
            n = int(abs(remaining) / step + 1e-9)
            if n == 0:
                continue
            keys += ["+" if target > level else "-"] * abs(target - level)
            level = target
            keys += [plus if remaining > 0 else minus] * n
            remaining -= np.sign(remaining) * n * step
    return keys


def _run_keys(session, keyboard, keys: list[str]) -> None:
    for key in keys:
        keyboard.handle_key(key)
        for _ in range(3):  # 30 ms between presses: a key's auto-repeat
            session.tick()


def _settle(session, goal: np.ndarray, limit: float = 8.0) -> None:
    end = session.cell.clock.now() + limit
    while session.cell.clock.now() < end:
        session.tick()
        if np.linalg.norm(session.cell.arm.tcp_pose()[:3, 3] - goal[:3, 3]) < 0.0015:
            break


def bench_keyboard_session() -> dict:
    """Teaching the tray from scratch with the keyboard: the assist keys (the scripted
    session of the tests) against jogging alone to the same keyframes (today's keys
    without the assists), presses and robot time; and whether the task runs first time."""
    from pbd.teach.dry_run import dry_run
    from pbd.teach.task_builder import write_task
    from tests.teach.helpers import ASSISTED_KEYS, press_keys

    out: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        examples, cell, keyboard, session = _scratch_session(Path(tmp) / "assisted")
        try:
            presses, robot_s = press_keys(session, keyboard, ASSISTED_KEYS)
            goals = {k: kf.world_T_tcp for k, kf in session.keyframes.items()}
            task = examples / "assisted.json"
            write_task(task, "assisted", session.actions, session.library, session.sightings)
        finally:
            cell.close()
        outcome = dry_run(task, examples / "cells" / "sim_panda.json")
        out["assisted"] = {
            "presses": presses,
            "robot_time_s": round(robot_s, 1),
            "task_runs_first_time": outcome.success,
            "dry_run": outcome.message,
        }
        examples, cell, keyboard, session = _scratch_session(Path(tmp) / "jogged")
        try:
            start = cell.clock.now()
            keys = [" "]
            _run_keys(session, keyboard, [" "])
            order = ["pre_grasp", "grasp", "c", "post_grasp", "pre_place", "place", "v",
                     "post_place"]  # fmt: skip
            for name in order:
                if name in ("c", "v"):
                    _run_keys(session, keyboard, [name])
                    keys.append(name)
                    # As a person would: wait for the hold (close) or the fingers (open).
                    end = cell.clock.now() + 3.0
                    while cell.clock.now() < end and (
                        session.pressure is None
                        if name == "c"
                        else session.grip is not None or cell.gripper.status().moving
                    ):
                        session.tick()
                    continue
                goal, tcp = goals[name], cell.arm.tcp_pose()
                yaw = math.remainder(
                    math.atan2(goal[1, 0], goal[0, 0]) - math.atan2(tcp[1, 0], tcp[0, 0]),
                    2 * math.pi,
                )
                jog = _jog_presses(keyboard, goal[:3, 3] - tcp[:3, 3], yaw)
                _run_keys(session, keyboard, jog)
                _settle(session, goal)
                key = {v: k for k, v in BUTTON_KEYS.items()}[name]
                _run_keys(session, keyboard, [key])
                keys += [*jog, key]
            _run_keys(session, keyboard, ["S"])
            keys.append("S")
            out["jogged"] = {
                "presses": len(keys),
                "robot_time_s": round(cell.clock.now() - start, 1),
                "keyframes_captured": sorted(session.keyframes),
                "refused": [e.message for e in session.events if e.kind == "refused"],
            }
        finally:
            cell.close()
    out["bar"] = {
        "presses_le_30": out["assisted"]["presses"] <= 30,
        "robot_time_le_90_s": out["assisted"]["robot_time_s"] <= 90.0,
        "task_runs_first_time": out["assisted"]["task_runs_first_time"],
    }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print the JSON object only")
    parser.add_argument("--n", type=int, default=3000, help="samples per timing")
    args = parser.parse_args()
    with single_threaded_blas():
        result = {
            "benchmark": "teach",
            "teleop": bench_teleop(args.n),
            "session": bench_session(args.n),
            "recorder": bench_recorder(args.n),
            "relatch": bench_relatch(50),
            "keyboard_session": bench_keyboard_session(),
        }
    out = ROOT / "benchmarks" / "results" / "teach.json"
    out.write_text(json.dumps(result, indent=1) + "\n")
    if args.json:
        print(json.dumps(result))
    else:
        print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
