"""Cycle-time benchmark: every example task on its sim cell against a lower bound through
the same stop points, and against UR-default ``movel``s through them, one run.

Per example (``Engine.load(task, cell, auto_confirm=True)``, run to the end):

- the run's figures: simulated time, motion time (the report's ``time_shares_s``),
  the worst placement error, seen and true, mm;
- the stop points: the TCP is sampled at every control step of the sim (500 Hz,
  ``cell.on_step``); it is at rest where its linear speed is under
  :data:`REST_LINEAR_SPEED` and its angular speed under :data:`REST_ANGULAR_SPEED`,
  however briefly: no motion passes a point at under 1 mm/s faster than one that
  stops there, and a tracked arm that stops between two trajectories is under it for
  a few milliseconds only (its feedback takes up the lag, so it stops more abruptly
  than the reference's jerk-limited taper). Every maximal run of rest is a stop (the
  trace's first and last samples are stops too); consecutive stops at the same pose
  are one.
  Every motion between two consecutive stops is one segment;
- the lower bound through those stops: per segment the time-optimal jerk-limited
  rest-to-rest profile (``ruckig``, one degree of freedom) at the cell's TCP limits
  (the cell file's ``safety``) over the straight-line distance and, separately, over the
  rotation angle between the two stops, the longer of the two; summed. A segment that
  passed via-points without stopping (a motion sent to take over from another through
  a rounded corner, :meth:`Trace.watch_corners`) is as long as the polyline through
  them or the path the TCP took, the shorter: the bound runs that length at the limits
  with its turns free, a path a straight line between the stops could not take (the
  retreat out of a fixture is vertical). Plus the
  gripper's travel while the arm is at rest at the gripper's ``max_speed``, one frame
  period (:data:`FRAME_PERIOD_S`) per camera capture, and the task's own ``Wait``
  durations (a machine's cycle: no program of the task is shorter than it; the ratio
  without them is reported too);
- the peer: the same stops as a program of UR-default ``movel``s (:data:`UR_SPEED`,
  :data:`UR_ACCEL`, trapezoidal, no jerk limit, the rotation carried along in the
  same time; a pure rotation, under :data:`PURE_ROTATION_M` of travel, at the same
  numbers read as rad/s and rad/s² as URScript does) plus the same gripper, camera
  and waiting time.

Per example also: how each via-point passed without stopping was passed (``via_points``:
the TCP's nearest distance, its speed there, its largest acceleration within
:data:`NEAR_CORNER_S`), and the same task run with ``"blend": 0`` on every Grasp and
Move (``sim_time_s_every_blend_0``: what passing via-points gains).

``--franka`` also runs the wafer task on franky-sim (the Franka backend against
MuJoCo, tests/cell/franka's set-up: ``FrankySim``, ``franka_copy``,
``MujocoHandCamera``; about 40 s of wall time, so off by default). Robot time is the
report's ``sim_time_s``; the TCP is the joint velocities commanded every robot cycle
(1 kHz, ``record_commands``) integrated and pinned to the measured joints at every
engine tick (:func:`joints_between_ticks`), the gripper's width read at the ticks; the
true placement error is measured in MuJoCo's state.

``sim_time_s`` is the cell clock's reading at the end, so it holds what ran before the
run too (the sim's tactile tare, 0.05 s; on franky-sim the robot's time since its link
came up, about 2.5 s): ``clock_at_start_s`` and ``ratio_to_bound_from_run_start`` say
how much.

    python benchmarks/cycle_time.py --json [--franka] [--example NAME ...]

writes benchmarks/results/cycle_time.json (``--out`` elsewhere) and prints it with
``--json``, a summary without.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import platform
import shutil
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from ruckig import InputParameter, Result, Ruckig, Trajectory

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from environment import version  # noqa: E402  (beside this script)

from pbd.bt.engine import Engine, RunReport  # noqa: E402
from pbd.bt.primitives.wait import WaitBehaviour  # noqa: E402
from pbd.cell.interfaces import TrajectoryGoal  # noqa: E402
from pbd.dsl.cell import CellFile  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "cycle_time.json"
EXAMPLES = ROOT / "examples"
CELLS = EXAMPLES / "cells"
TASKS: dict[str, tuple[Path, Path]] = {
    "wafer_tray_stacking": (EXAMPLES / "wafer_tray_stacking.json", CELLS / "sim_panda.json"),
    "machine_tending": (EXAMPLES / "machine_tending.json", CELLS / "sim_panda.json"),
    "sort_parts": (EXAMPLES / "sort_parts.json", CELLS / "sim_sorting.json"),
}
REST_LINEAR_SPEED = 1e-3
"""TCP linear speed under which the arm is at rest, m/s."""
REST_ANGULAR_SPEED = 0.01
"""TCP angular speed under which the arm is at rest, rad/s."""
SAME_STOP_M = 5e-5
"""Two consecutive stops nearer than this (and :data:`SAME_STOP_RAD`) are one, m."""
SAME_STOP_RAD = 5e-4
AT_STOP_SLACK_S = 0.0011
"""An instant this near a stop's ends is at the stop, s (the sim's clock and the control
steps' samples differ by float rounding; a 1 kHz robot's samples are 1 ms apart)."""
CORNER_WINDOW_S = 3.0
"""A via-point is passed within this long after the motion through it is sent, s."""
NEAR_CORNER_S = 0.2
"""The TCP's acceleration is reported within this long of passing a via-point, s."""
FRAME_PERIOD_S = 1.0 / 30.0
"""One camera frame of the bound, s (a 30 fps camera)."""
UR_SPEED = 0.25
"""URScript ``movel``'s default tool speed, m/s."""
UR_ACCEL = 1.2
"""URScript ``movel``'s default tool acceleration, m/s²."""
PURE_ROTATION_M = 1e-3
"""A peer segment with less travel than this is a pure rotation, m."""
SPEED_CLASSES = {"peak_le_0.31_of_max": 0.31, "peak_le_0.51_of_max": 0.51, "faster": math.inf}
"""Segments by their peak TCP speed, a fraction of the cell's limit: pbd's approaches
run at 0.3 of it, a held object and a ``speed: 0.5`` step at half."""
BARS = {"ratio_to_bound_le": 1.25, "wafer_sim_time_s_le": 20.0, "placement_error_mm_le": 0.2}
WAFER = "wafer_tray_stacking"


@dataclass(frozen=True)
class TcpLimits:
    """The TCP limits the bound's profiles run at (the cell file's ``safety``)."""

    speed: float
    accel: float
    jerk: float
    angular_speed: float
    angular_accel: float
    angular_jerk: float

    @classmethod
    def of(cls, cell: CellFile) -> TcpLimits:
        """The cell's limits; the angular jerk scaled from the linear one as the
        accelerations are (the safety block gives no angular jerk)."""
        s = cell.safety
        angular_jerk = s.max_tcp_jerk * s.max_tcp_angular_accel / s.max_tcp_accel
        return cls(
            s.max_tcp_speed,
            s.max_tcp_accel,
            s.max_tcp_jerk,
            s.max_tcp_angular_speed,
            s.max_tcp_angular_accel,
            angular_jerk,
        )


@dataclass
class Trace:
    """The TCP at every control step and the gripper's width wherever it was read."""

    times: list[float] = field(default_factory=list)
    poses: list[np.ndarray] = field(default_factory=list)
    gripper_times: list[float] = field(default_factory=list)
    widths: list[float] = field(default_factory=list)
    captures: list[float] = field(default_factory=list)
    """The instants of the camera's captures."""
    corners: list[tuple[float, np.ndarray]] = field(default_factory=list)
    """The via-points a motion was sent to pass without stopping: when, and where (the TCP
    position at the end of the motion it took over from)."""

    def sample(self, now: float, pose: np.ndarray, width: float) -> None:
        """The TCP's pose and the gripper's width at ``now``."""
        self.times.append(now)
        self.poses.append(np.array(pose, dtype=float))
        self.sample_gripper(now, width)

    def sample_gripper(self, now: float, width: float) -> None:
        self.gripper_times.append(now)
        self.widths.append(width)

    def watch_corners(self, arm: Any, clock: Callable[[], float]) -> None:
        """Wrap ``arm.set_goal`` so every goal that takes over from another through a rounded
        corner is counted, with the corner (its fallback starts there, at rest)."""
        set_goal = arm.set_goal

        def watched(goal: Any) -> None:
            if isinstance(goal, TrajectoryGoal) and goal.follows and goal.follows[1] > -math.inf:
                corner = goal.fallback.profiles[0].points[0]
                self.corners.append((clock(), (arm.world_T_base @ arm.model.fk(corner))[:3, 3]))
            set_goal(goal)

        arm.set_goal = watched

    def count_captures(self, camera: Any, clock: Callable[[], float]) -> None:
        """Wrap ``camera.capture`` so every frame taken is counted (and when)."""
        capture = camera.capture

        def counted() -> Any:
            self.captures.append(clock())
            return capture()

        camera.capture = counted


@dataclass
class Stop:
    """One rest of the arm: when it arrived and left, and its pose then."""

    arrived: float
    left: float
    arrival: np.ndarray
    departure: np.ndarray


def rotation_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray | float:
    """Angle of the rotation from ``a``'s orientation to ``b``'s (4x4 or 3x3, batched)."""
    ra, rb = a[..., :3, :3], b[..., :3, :3]
    trace = np.einsum("...ji,...ji->...", ra, rb)
    return np.arccos(np.clip((trace - 1.0) / 2.0, -1.0, 1.0))


def rest_runs(times: np.ndarray, poses: np.ndarray) -> list[tuple[int, int]]:
    """Sample index ranges ``(first, last)`` where the TCP was at rest (the speeds are
    those of each interval between two samples)."""
    dt = np.diff(times)
    linear = np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1) / dt
    angular = rotation_angle(poses[:-1], poses[1:]) / dt
    rest = (linear < REST_LINEAR_SPEED) & (angular < REST_ANGULAR_SPEED)
    runs, n, i = [], len(rest), 0
    while i < n:
        if not rest[i]:
            i += 1
            continue
        j = i
        while j < n and rest[j]:
            j += 1
        runs.append((i, j))
        i = j
    return runs


def find_stops(times: np.ndarray, poses: np.ndarray) -> tuple[list[Stop], int]:
    """The distinct stops in order (the first and last sample included) and how many
    consecutive rests were merged as the same pose."""
    runs = rest_runs(times, poses)
    if not runs or runs[0][0] > 0:
        runs.insert(0, (0, 0))
    if runs[-1][1] < len(times) - 1:
        runs.append((len(times) - 1, len(times) - 1))
    stops: list[Stop] = []
    merged = 0
    for i, j in runs:
        stop = Stop(float(times[i]), float(times[j]), poses[i], poses[j])
        if stops:
            last = stops[-1]
            moved = np.linalg.norm(stop.arrival[:3, 3] - last.departure[:3, 3])
            turned = rotation_angle(last.departure, stop.arrival)
            if moved < SAME_STOP_M and turned < SAME_STOP_RAD:
                last.left, last.departure = stop.left, stop.departure
                merged += 1
                continue
        stops.append(stop)
    return stops, merged


def optimal_time(distance: float, speed: float, accel: float, jerk: float) -> float:
    """Shortest rest-to-rest time over ``distance`` at these limits (ruckig, 1 DoF)."""
    if distance <= 0.0:
        return 0.0
    otg, inp, trajectory = Ruckig(1), InputParameter(1), Trajectory(1)
    inp.current_position, inp.target_position = [0.0], [float(distance)]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [speed], [accel], [jerk]
    result = otg.calculate(inp, trajectory)
    if result != Result.Working:
        raise RuntimeError(f"ruckig: {result} over {distance} at {speed}, {accel}, {jerk}")
    return float(trajectory.duration)


def trapezoid_time(distance: float, speed: float, accel: float) -> float:
    """Rest-to-rest time over ``distance`` of a trapezoidal profile (no jerk limit)."""
    if distance <= 0.0:
        return 0.0
    if distance >= speed * speed / accel:
        return distance / speed + speed / accel
    return 2.0 * float(np.sqrt(distance / accel))


def segments(
    stops: list[Stop],
    limits: TcpLimits,
    times: np.ndarray,
    poses: np.ndarray,
    corners: list[tuple[float, np.ndarray]] = (),
) -> list[dict[str, float]]:
    """Each motion between two consecutive stops: its travel, its time and peak speed in
    the run, the bound's and the peer's time. Its travel is the straight line between the
    stops, or where it passed via-points without stopping (``corners``), the polyline
    through them or the path the TCP took, the shorter (a rounded corner is shorter than
    the polyline): the bound is then the path's at the limits, its turns free."""
    step_lengths = np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1)
    speed = step_lengths / np.diff(times)
    passed = [(passed_at(times, poses, t, p), p) for t, p in corners]
    out = []
    for a, b in itertools.pairwise(stops):
        i, j = np.searchsorted(times, [a.left, b.arrived])
        peak = float(speed[i:j].max()) if j > i else 0.0
        distance = float(np.linalg.norm(b.arrival[:3, 3] - a.departure[:3, 3]))
        via = [p for t, p in sorted(passed, key=lambda c: c[0]) if a.left < t < b.arrived]
        if via:
            points = [a.departure[:3, 3], *via, b.arrival[:3, 3]]
            polyline = sum(float(np.linalg.norm(q - p)) for p, q in itertools.pairwise(points))
            distance = min(polyline, float(step_lengths[i:j].sum()))
        angle = float(rotation_angle(a.departure, b.arrival))
        linear = optimal_time(distance, limits.speed, limits.accel, limits.jerk)
        angular = optimal_time(
            angle, limits.angular_speed, limits.angular_accel, limits.angular_jerk
        )
        ur = trapezoid_time(distance, UR_SPEED, UR_ACCEL)
        if distance < PURE_ROTATION_M:
            ur = max(ur, trapezoid_time(angle, UR_SPEED, UR_ACCEL))
        out.append(
            {
                "start_s": a.left,
                "via_points": len(via),
                "distance_m": distance,
                "angle_rad": angle,
                "run_s": b.arrived - a.left,
                "peak_speed": peak,
                "bound_s": max(linear, angular),
                "rotation_bound": angular > linear,
                "ur_movel_s": ur,
            }
        )
    return out


def passed_at(times: np.ndarray, poses: np.ndarray, sent: float, corner: np.ndarray) -> float:
    """When the TCP came nearest ``corner`` after the motion through it was ``sent``
    (within :data:`CORNER_WINDOW_S`)."""
    i, j = np.searchsorted(times, [sent, sent + CORNER_WINDOW_S])
    if j <= i:
        return sent
    near = np.linalg.norm(poses[i:j, :3, 3] - corner, axis=1)
    return float(times[i + int(np.argmin(near))])


def passing_figures(
    times: np.ndarray, poses: np.ndarray, sent: float, corner: np.ndarray
) -> dict[str, float]:
    """How the TCP passed a via-point: its nearest distance to it, its speed there, and its
    largest acceleration within :data:`NEAR_CORNER_S` of that instant, sampled as traced
    (every control step)."""
    at = passed_at(times, poses, sent, corner)
    i = int(np.searchsorted(times, at))
    lo, hi = np.searchsorted(times, [at - NEAR_CORNER_S, at + NEAR_CORNER_S])
    p, t = poses[lo : hi + 1, :3, 3], times[lo : hi + 1]
    velocity = np.diff(p, axis=0) / np.diff(t)[:, None]
    accel = np.linalg.norm(np.diff(velocity, axis=0), axis=1) / np.diff(t)[1:]
    speed = np.linalg.norm(velocity, axis=1)
    return {
        "nearest_mm": round(float(np.linalg.norm(poses[i, :3, 3] - corner)) * 1e3, 2),
        "speed_mps": round(float(speed[min(i - lo, len(speed) - 1)]), 3),
        "max_accel_mps2": round(float(accel.max()), 2) if len(accel) else 0.0,
    }


def gripper_travel_at_rest(trace: Trace, stops: list[Stop]) -> tuple[float, float]:
    """The gripper's travel (m) while the arm stood at a stop, and while it moved."""
    t = np.asarray(trace.gripper_times)
    w = np.asarray(trace.widths)
    if len(t) < 2:
        return 0.0, 0.0
    change, middle = np.abs(np.diff(w)), (t[:-1] + t[1:]) / 2.0
    at_rest = np.zeros(len(change), dtype=bool)
    for s in stops:
        at_rest |= (middle >= s.arrived - AT_STOP_SLACK_S) & (middle <= s.left + AT_STOP_SLACK_S)
    return float(change[at_rest].sum()), float(change[~at_rest].sum())


def task_waits_s(engine: Engine, report: RunReport) -> float:
    """The ``Wait`` steps' specified durations, over every Wait the run finished."""
    durations = {
        b.pointer: float(b.step.duration)
        for b in engine.root.iterate()
        if isinstance(b, WaitBehaviour)
    }
    return sum(
        durations.get(s.pointer, 0.0)
        for s in report.steps
        if s.primitive == "Wait" and s.status == "success"
    )


def figures(
    report: RunReport,
    trace: Trace,
    times: np.ndarray,
    poses: np.ndarray,
    limits: TcpLimits,
    gripper_speed: float,
    waits_s: float,
    clock_at_start: float,
) -> dict[str, Any]:
    """The run's figures, its stops and segments, the bound and the peer.

    ``clock_at_start``: the cell's clock when the run began (the report's ``sim_time_s``
    is the clock's reading at the end, not the run's length)."""
    data = report.as_json()
    stops, merged = find_stops(times, poses)
    segs = segments(stops, limits, times, poses, trace.corners)
    corners = [passing_figures(times, poses, t, p) for t, p in trace.corners]
    gripper_m, gripper_moving_m = gripper_travel_at_rest(trace, stops)
    gripper_s = gripper_m / gripper_speed
    camera_s = len(trace.captures) * FRAME_PERIOD_S
    slack = AT_STOP_SLACK_S
    at_rest = sum(
        any(s.arrived - slack <= c <= s.left + slack for s in stops) for c in trace.captures
    )
    motion_bound = sum(s["bound_s"] for s in segs)
    peer_motion = sum(s["ur_movel_s"] for s in segs)
    bound = motion_bound + gripper_s + camera_s + waits_s
    peer = peer_motion + gripper_s + camera_s + waits_s
    sim = float(data["sim_time_s"])
    placements = data["placements"]
    seen = [p["error_m"] for p in placements]
    true = [p["true_error_m"] for p in placements if p["true_error_m"] is not None]
    run_s = sum(s["run_s"] for s in segs)
    excess = dict.fromkeys(SPEED_CLASSES, 0.0)
    for seg in segs:
        fraction = seg["peak_speed"] / limits.speed
        name = next(n for n, top in SPEED_CLASSES.items() if fraction <= top)
        excess[name] += seg["run_s"] - seg["bound_s"]
    stopped_s = sum(s.left - s.arrived for s in stops)
    worst = sorted(segs, key=lambda s: s["run_s"] - s["bound_s"], reverse=True)[:3]
    return {
        "status": data["status"],
        "failure": data["failure"],
        "sim_time_s": round(sim, 3),
        "motion_s": round(data["time_shares_s"]["motion"], 3),
        "time_shares_s": {k: round(v, 3) for k, v in data["time_shares_s"].items()},
        "cycle_times_s": [round(c["seconds"], 3) for c in data["cycle_times_s"]],
        "placements": len(placements),
        "placement_error_mm": round(max(seen) * 1e3, 4) if seen else None,
        "placement_true_error_mm": round(max(true) * 1e3, 4) if true else None,
        "stops": len(stops),
        "stops_merged": merged,
        "segments": len(segs),
        "via_points_passed": sum(s["via_points"] for s in segs),
        "via_points": corners,
        "segments_rotation_bound": sum(s["rotation_bound"] for s in segs),
        "time_account_s": {
            "segments_run": round(run_s, 3),
            "segments_bound": round(motion_bound, 3),
            "at_stops_run": round(stopped_s, 3),
            "at_stops_bound": round(gripper_s + camera_s + waits_s, 3),
            "before_first_sample": round(float(times[0]), 3),
            "after_last_sample": round(sim - float(times[-1]), 3),
        },
        "segments_excess_by_peak_speed_s": {k: round(v, 3) for k, v in excess.items()},
        "travel_m": round(sum(s["distance_m"] for s in segs), 4),
        "rotation_rad": round(sum(s["angle_rad"] for s in segs), 4),
        "gripper_travel_at_rest_m": round(gripper_m, 4),
        "gripper_travel_moving_m": round(gripper_moving_m, 4),
        "camera_captures": len(trace.captures),
        "camera_captures_at_rest": at_rest,
        "bound_s": {
            "motion": round(motion_bound, 3),
            "gripper": round(gripper_s, 3),
            "camera": round(camera_s, 3),
            "task_waits": round(waits_s, 3),
            "total": round(bound, 3),
        },
        "ratio_to_bound": round(sim / bound, 3),
        "clock_at_start_s": round(clock_at_start, 3),
        "ratio_to_bound_from_run_start": round((sim - clock_at_start) / bound, 3),
        "ratio_to_bound_without_task_waits": round((sim - waits_s) / (bound - waits_s), 3),
        "ur_movel_s": {"motion": round(peer_motion, 3), "total": round(peer, 3)},
        "ratio_to_ur_movel": round(sim / peer, 3),
        "largest_excess_segments": [
            {
                "start_s": round(s["start_s"], 3),
                "distance_mm": round(s["distance_m"] * 1e3, 2),
                "angle_deg": round(float(np.degrees(s["angle_rad"])), 2),
                "run_s": round(s["run_s"], 3),
                "bound_s": round(s["bound_s"], 3),
                "peak_speed_mps": round(s["peak_speed"], 3),
            }
            for s in worst
        ],
    }


def run_example(name: str) -> dict[str, Any]:
    """One example on its sim cell, the TCP sampled every control step."""
    task, cell = TASKS[name]
    engine = Engine.load(task, cell, auto_confirm=True)
    trace = Trace()
    sim = engine.cell
    sim.on_step = lambda c: trace.sample(
        c.clock.now(), c.arm.tcp_pose(), c.gripper.status().width_m
    )
    trace.count_captures(sim.camera, sim.clock.now)
    trace.watch_corners(sim.arm, sim.clock.now)
    clock_at_start = sim.clock.now()
    started = time.perf_counter()
    try:
        report = engine.run()
    finally:
        engine.close()
    wall = time.perf_counter() - started
    cell_file = engine.cell_file
    result = figures(
        report,
        trace,
        np.asarray(trace.times),
        np.asarray(trace.poses),
        TcpLimits.of(cell_file),
        cell_file.gripper.max_speed,
        task_waits_s(engine, report),
        clock_at_start,
    )
    return {
        "task": str(task.relative_to(ROOT)),
        "cell": str(cell.relative_to(ROOT)),
        "wall_s": round(wall, 2),
        **result,
        "sim_time_s_every_blend_0": round(time_without_blends(task, cell), 3),
    }


def time_without_blends(task: Path, cell: Path) -> float:
    """The task's simulated time with ``"blend": 0`` on every Grasp and Move (its own
    and its included tasks'): what passing via-points gains, in the same run."""
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / "examples"
        shutil.copytree(EXAMPLES, copy)
        for path in [copy / task.name, *(copy / "tasks").glob("*.json")]:
            data = json.loads(path.read_text(encoding="utf-8"))
            _stop_everywhere(data.get("steps", []))
            path.write_text(json.dumps(data), encoding="utf-8")
        engine = Engine.load(copy / task.name, copy / cell.relative_to(EXAMPLES), auto_confirm=True)
        try:
            return float(engine.run().sim_time_s)
        finally:
            engine.close()


def _stop_everywhere(steps: list[dict[str, Any]]) -> None:
    for step in steps:
        if step.get("type") in ("Grasp", "Move"):
            step["blend"] = 0
        for key in ("steps", "alternatives"):
            _stop_everywhere(step.get(key, []))


def joints_between_ticks(
    command_times: np.ndarray,
    commands: np.ndarray,
    q0: np.ndarray,
    tick_times: np.ndarray,
    tick_q: np.ndarray,
) -> tuple[np.ndarray, float]:
    """The joints at every robot cycle: the commanded velocities integrated
    (``q(t_k+1) = q(t_k) + dq_k (t_k+1 - t_k)``), pinned to the measured joints at every
    engine tick (the difference interpolated between ticks). The robot does not follow
    its commands exactly (the integral alone is off by up to 0.05 rad after 30 s on
    franky-sim), and the measured joints are read only at the ticks; both together give
    the 1 kHz motion with the measured positions. Returns the joints and the largest
    joint difference (rad) the pinning took out."""
    steps = np.diff(command_times)[:, None] * commands[:-1]
    q = q0 + np.vstack([np.zeros((1, len(q0))), np.cumsum(steps, axis=0)])
    at_ticks = np.array([np.interp(tick_times, command_times, q[:, j]) for j in range(q.shape[1])])
    off = tick_q - at_ticks.T
    pinned = (
        q + np.array([np.interp(command_times, tick_times, off[:, j]) for j in range(q.shape[1])]).T
    )
    return pinned, float(np.abs(off).max())


def run_franka() -> dict[str, Any]:
    """The wafer task on franky-sim (tests/cell/franka's rig); robot time is the report's."""
    sys.path.insert(0, str(ROOT / "tests" / "cell" / "franka"))
    from franky_rig import FrankySim, scene_command
    from mujoco_camera import MujocoHandCamera
    from test_franka_wafer_trays import bottom, franka_copy, mujoco_poses

    from pbd import geometry
    from pbd.bt.engine import load_cell

    sim_cell, objects, _ = load_cell(TASKS[WAFER][1])
    started = time.perf_counter()
    trace = Trace()
    ticks: list[tuple[float, np.ndarray]] = []

    def tick(engine: Engine) -> None:
        state = engine.cell.arm.state()
        ticks.append((state.time, state.q.copy()))
        trace.sample_gripper(engine.cell.clock.now(), engine.cell.gripper.status().width_m)

    with (
        tempfile.TemporaryDirectory() as tmp,
        FrankySim(scene_command(sim_cell, objects), ready_port=1400) as franky,
    ):
        task, cell_path = franka_copy(Path(tmp), franky.host)
        engine = Engine.load(task, cell_path, auto_confirm=True)
        with engine:
            cell = engine.cell
            cell.camera.source = MujocoHandCamera(franky.host)
            trace.count_captures(cell.camera, cell.clock.now)
            trace.watch_corners(cell.arm, cell.clock.now)
            engine.tick_listeners.append(tick)
            arm = cell.arm
            first = arm.state()
            ticks.append((first.time, first.q.copy()))
            arm.record_commands(True)
            report = engine.run()
            command_times, commands = arm.recorded_commands()
            truth = mujoco_poses(franky.host)
            placements = engine.ctx.placements
            model, world_T_base = arm.model, arm.world_T_base
            cell_file = engine.cell_file
            waits = task_waits_s(engine, report)
    wall = time.perf_counter() - started
    tick_times = np.array([t for t, _ in ticks])
    q, pinned_rad = joints_between_ticks(
        command_times, commands, first.q, tick_times, np.array([q for _, q in ticks])
    )
    poses = np.array([world_T_base @ model.fk(qk) for qk in q])
    result = figures(
        report,
        trace,
        np.asarray(command_times),
        poses,
        TcpLimits.of(cell_file),
        cell_file.gripper.max_speed,
        waits,
        first.time,
    )
    errors = []
    for p in placements:
        target_T_object = geometry.invert(p.world_T_target) @ p.intended
        meant = bottom(truth, objects, p.target_instance) @ target_T_object
        actual = bottom(truth, objects, p.object)
        errors.append(float(np.linalg.norm(actual[:3, 3] - meant[:3, 3])))
    result["placement_true_error_mm"] = round(max(errors) * 1e3, 4) if errors else None
    return {
        "ran": True,
        "task": str(TASKS[WAFER][0].relative_to(ROOT)),
        "cell": "examples/cells/sim_panda.json on the franka backend (franky-sim, MuJoCo)",
        "gripper_max_speed": cell_file.gripper.max_speed,
        "robot_time": "the report's sim_time_s (the robot's clock)",
        "true_error_from": "MuJoCo's state",
        "commands_pinned_to_ticks_rad": round(pinned_rad, 4),
        "wall_s": round(wall, 2),
        **result,
    }


def bars_met(examples: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Each example against the bars: within 1.25x its bound, placements within 0.2 mm
    as seen, the wafer task within 20 s of simulated time."""
    met: dict[str, Any] = {}
    for name, r in examples.items():
        error = r["placement_error_mm"]
        met[name] = {
            "success": r["status"] == "success",
            "ratio_to_bound_le_1.25": r["ratio_to_bound"] <= BARS["ratio_to_bound_le"],
            "placement_error_le_0.2mm": error is not None
            and error <= BARS["placement_error_mm_le"],
        }
        if name == WAFER:
            met[name]["sim_time_le_20s"] = r["sim_time_s"] <= BARS["wafer_sim_time_s_le"]
    return met


def run(names: list[str], franka: bool) -> dict[str, Any]:
    """The whole benchmark, one process."""
    result: dict[str, Any] = {
        "benchmark": "cycle_time",
        "stops": f"TCP at rest (< {REST_LINEAR_SPEED * 1e3:g} mm/s and < "
        f"{REST_ANGULAR_SPEED:g} rad/s), however briefly, sampled every control step",
        "bound": "per segment between consecutive stops the time-optimal jerk-limited "
        f"profile (ruckig {version('ruckig')}, 1 DoF) at the cell's TCP limits over the "
        "straight-line distance and over the rotation angle, the longer; + gripper travel "
        "at rest / max_speed + camera captures x 1/30 s + the task's Wait durations",
        "peer": f"UR-default movel through the same stops ({UR_SPEED} m/s, {UR_ACCEL} m/s² "
        "trapezoidal, rotation carried along) + the same gripper, camera and Wait time",
        "examples": {},
    }
    for name in names:
        result["examples"][name] = run_example(name)
        print(f"{name} done", file=sys.stderr, flush=True)
    result["franka"] = run_franka() if franka else {"ran": False, "why": "not asked (--franka)"}
    result["bars"] = BARS
    result["bars_met"] = bars_met(result["examples"])
    result["meets_bars"] = all(all(m.values()) for m in result["bars_met"].values())
    result["machine"] = {
        "python": platform.python_version(),
        "processor": platform.machine(),
        "cpus": os.cpu_count(),
        "load_average_1min": round(os.getloadavg()[0], 2),
    }
    return result


def lines(result: dict[str, Any]) -> Iterator[str]:
    """The human-readable summary."""
    runs = dict(result["examples"])
    if result["franka"]["ran"]:
        runs["wafer on franky-sim"] = result["franka"]
    for name, r in runs.items():
        b = r["bound_s"]
        yield (
            f"{name:22} {r['status']}: {r['sim_time_s']:.2f} s (motion {r['motion_s']:.2f}), "
            f"bound {b['total']:.2f} s (motion {b['motion']:.2f}, gripper {b['gripper']:.2f}, "
            f"camera {b['camera']:.2f}, waits {b['task_waits']:.2f}) -> "
            f"x{r['ratio_to_bound']:.2f}; UR movel {r['ur_movel_s']['total']:.2f} s -> "
            f"x{r['ratio_to_ur_movel']:.2f}; {r['stops']} stops, placement "
            f"{r['placement_error_mm']} mm seen, {r['placement_true_error_mm']} mm true"
        )
    if not result["franka"]["ran"]:
        yield f"franky-sim: not run ({result['franka']['why']})"
    yield f"meets bars: {result['meets_bars']} {json.dumps(result['bars_met'])}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print the JSON result")
    parser.add_argument(
        "--example", action="append", choices=sorted(TASKS), help="only these (repeatable)"
    )
    parser.add_argument("--franka", action="store_true", help="also the wafer task on franky-sim")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args()
    result = run(args.example or list(TASKS), args.franka)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n", encoding="utf-8")
    print(json.dumps(result, indent=1) if args.json else "\n".join(lines(result)), flush=True)


if __name__ == "__main__":
    main()
