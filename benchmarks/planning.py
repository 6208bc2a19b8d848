"""Planning benchmark: blocked transfers planned by pbd and by OMPL's RRT-Connect, one run.

The problems (fixed seed): per robot (Panda, UR5e), scenes of the table and 1-10
random boxes (3-30 cm a side, yawed, centred in x 0.2-0.8 m, y -0.5-0.5 m, z 0-0.6 m,
none within :data:`BASE_CLEARANCE` of the base's axis), and in each scene start and
goal configurations that are free in the scene while the straight joint line between
them is not: a blocked transfer. ``--sampling task`` (the default) draws them as the
run makes them, the IK (seeded at home) of a random TCP pose over the table, pointing
down within 30 degrees; ``--sampling joint`` uniformly in the joint limits (within
+-pi), which draws many transfers no planner can make (the UR5e's shoulder on either
side of the table). Per problem, in turns (the order alternating, so both see the
same machine load; first calls warmed up, the collector held off):

- ``pbd``: :func:`pbd.motion.planner.plan_transfer` (roboplan's RRT-Connect and
  shortcutting, the path verified in the scene) then
  :func:`pbd.motion.trajectory.time_parameterize`;
- ``ompl``: OMPL 2.0's RRT-Connect over the same scene's collision test
  (``scene.collides`` as the state validity checker, motions checked every 0.01 rad
  of joint-space distance),
  ``simplifySolution``, then the same time parameterization.

Solved: a path returned within :data:`TIME_LIMIT` of wall time. Times are over every
problem (a failure counts at the time it took; ``solved_*``: the solved ones). Every
returned path is checked again, sampled at 0.01 rad, against an independent model:
the URDF's collision meshes as triangle meshes (BVH, not the convex hulls pbd checks),
the gripper's hand and finger boxes, the same world boxes and the robot's checked self
pairs; its colliding states are counted. Each transfer pbd does not solve is given to
OMPL again for :data:`REFERENCE_TIME` (untimed), which tells a planner's failure from
a transfer that may have no path. Also timed: ``pbd validate`` of the shipped
stacking task on the sim cell.

    python benchmarks/planning.py --json [--problems 100] [--seed 0] [--sampling task]

writes benchmarks/results/planning.json (``--out`` elsewhere) and prints it with
``--json``, a summary without.
"""

from __future__ import annotations

import argparse
import gc
import itertools
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import coal
import numpy as np
import pinocchio as pin

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from environment import version  # noqa: E402  (beside this script)

from pbd import geometry  # noqa: E402
from pbd.control.reach import solve_ik  # noqa: E402
from pbd.control.robot import RobotModel  # noqa: E402
from pbd.control.safety import SafetyLimits  # noqa: E402
from pbd.motion.paths import RESOLUTION, through  # noqa: E402
from pbd.motion.planner import NoPath, plan_transfer  # noqa: E402
from pbd.motion.robot_collision import (  # noqa: E402
    FINGER_WIDTH,
    RobotCollision,
    ToolBody,
    finger_boxes,
    robot_collision,
)
from pbd.motion.scene import TOUCH, Body, MotionScene  # noqa: E402
from pbd.motion.shapes import Box, Shape  # noqa: E402
from pbd.motion.trajectory import time_parameterize  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "planning.json"
ROBOTS = ("panda", "ur5e")
TIME_LIMIT = 1.0
"""Wall time a planner has per problem, s (OMPL's solve gets all of it)."""
WIDTH = 0.08
"""The fingers' opening in every scene, m."""
TCP_LIMITS = SafetyLimits(max_linear_speed=0.5)
"""The TCP limits of the time parameterization (0.5 m/s, the other limits the defaults)."""
PROBLEMS_PER_SCENE = 5
BOXES = (1, 10)
BOX_SIZE = (0.03, 0.30)
BOX_CENTRE = ((0.2, 0.8), (-0.5, 0.5), (0.0, 0.6))
BASE_CLEARANCE = 0.15
"""No box comes nearer the base's z axis than this, m (it would hold the shoulder in
every configuration)."""
SAMPLE_RANGE = math.pi
"""``--sampling joint`` draws joints within the limits and within +-this, rad: the
UR5e's +-2 pi reaches every pose twice, and a transfer between task poses does not
wind a joint round."""
TCP_REGION = ((0.25, 0.75), (-0.45, 0.45), (0.05, 0.55))
"""``--sampling task``: where the TCP targets are drawn (world = base frame), m."""
TILT = math.radians(30)
"""``--sampling task``: largest tilt of the TCP's z from straight down, rad."""
REFERENCE_TIME = 10.0
"""OMPL's time on each transfer pbd failed, s: is there a path at all."""
BARS = {"solved_rate_ge": 0.99, "median_ms_le": 5.0, "p95_ms_le": 50.0, "colliding_states": 0}
TABLE = Body("table", Box((1.2, 1.0, 1.0)), geometry.transform(None, (0.45, 0.0, -0.5)), "table")
TASK = ROOT / "examples" / "wafer_tray_stacking.json"
CELL = ROOT / "examples" / "cells" / "sim_panda.json"


def tool(width: float = FINGER_WIDTH) -> list[ToolBody]:
    """The Franka Hand's hand and finger boxes (the sim cell's gripper), ``width`` apart."""
    return finger_boxes(0.1034, (0.063, 0.204, 0.058), (0.022, 0.02, 0.0545), 0.0095, width)


@dataclass
class Problem:
    """One blocked transfer in one scene."""

    robot: str
    scene_index: int
    start: np.ndarray
    goal: np.ndarray


@dataclass
class World:
    """One generated scene: its bodies, pbd's scene of them and the independent checker."""

    bodies: list[Body]
    scene: MotionScene
    check: MeshCheck


@dataclass
class Outcome:
    """One planner's answer to one problem."""

    solved: bool
    seconds: float
    waypoints: list[np.ndarray] = field(default_factory=list)
    duration_s: float = 0.0
    colliding_states: int = 0
    checked_states: int = 0
    error: str = ""


class MeshCheck:
    """The independent re-check: the URDF's collision meshes as triangle meshes (BVH),
    the tool's boxes at the scene's opening, the world's boxes, pbd's self pairs.

    The same rules as the scene: moving parts against every world body, the tool
    allowed :data:`TOUCH` into the table, the base link not checked."""

    def __init__(self, robot: RobotModel, rc: RobotCollision, bodies: list[Body]) -> None:
        assert robot.urdf is not None
        self.model = robot.model
        geom = pin.buildGeomFromUrdf(
            robot.model, str(robot.urdf), pin.COLLISION, package_dirs=[str(robot.urdf.parent)]
        )
        for i, obj in enumerate(geom.geometryObjects):  # rc.self_pairs index these
            assert robot.model.frames[obj.parentFrame].name == rc.names[i], (i, obj.name)
        tcp_id = robot.model.getFrameId(robot.tcp_frame)
        tcp = robot.model.frames[tcp_id]
        tool_ids = []
        for body in tool(WIDTH):  # placed at the scene's opening here, not moved there
            placement = tcp.placement * pin.SE3(body.tcp_T_body)
            obj = pin.GeometryObject(
                f"tool:{body.name}", tcp.parentJoint, tcp_id, placement, box(body.shape)
            )
            tool_ids.append(geom.addGeometryObject(obj))
            assert rc.names[tool_ids[-1]] == body.name
        robot_ids = list(range(len(geom.geometryObjects)))
        margins = []
        for body in bodies:
            w = geom.addGeometryObject(
                pin.GeometryObject(f"world:{body.name}", 0, 0, pin.SE3(body.pose), box(body.shape))
            )  # the base stands at the world's origin in every scene
            for i in robot_ids:
                if geom.geometryObjects[i].parentJoint > 0:
                    geom.addCollisionPair(pin.CollisionPair(i, w))
                    margins.append(TOUCH if i in tool_ids and body.kind != "obstacle" else 0.0)
        for a, b in rc.self_pairs:
            geom.addCollisionPair(pin.CollisionPair(a, b))
            margins.append(0.0)
        self.geom = geom
        self.meshes = sum("BVH" in type(o.geometry).__name__ for o in geom.geometryObjects)
        self.data = robot.model.createData()
        self.gdata = pin.GeometryData(geom)
        for request, margin in zip(self.gdata.collisionRequests, margins, strict=True):
            request.security_margin = -margin

    def colliding(self, waypoints: list[np.ndarray]) -> tuple[int, int]:
        """(colliding, checked) states of the path through ``waypoints`` at RESOLUTION."""
        states = through(waypoints, RESOLUTION)
        hits = 0
        for q in states:
            pin.updateGeometryPlacements(self.model, self.data, self.geom, self.gdata, q)
            hits += bool(pin.computeCollisions(self.geom, self.gdata, True))
        return hits, len(states)


def box(shape: Shape) -> coal.Box:
    """A box's Coal geometry, made here rather than taken from pbd's scene."""
    assert isinstance(shape, Box)
    return coal.Box(*shape.size)


def random_box(rng: np.random.Generator, index: int) -> Body:
    """A yawed box in the arm's workspace, clear of the base's axis."""
    while True:
        size = rng.uniform(*BOX_SIZE, 3)
        centre = [rng.uniform(*r) for r in BOX_CENTRE]
        yaw = rng.uniform(-math.pi, math.pi)
        pose = geometry.transform(geometry.axis_angle((0, 0, 1), yaw), centre)
        # the point of the box's footprint nearest the base's axis, in the box's frame
        axis_in_box = pose[:2, :2].T @ -np.asarray(centre[:2])
        nearest = np.clip(axis_in_box, -size[:2] / 2, size[:2] / 2)
        if np.linalg.norm(nearest - axis_in_box) >= BASE_CLEARANCE:
            return Body(f"box{index}", Box(tuple(float(s) for s in size)), pose, "obstacle")


def free_configuration(
    rng: np.random.Generator, robot: RobotModel, scene: MotionScene, sampling: str
) -> np.ndarray | None:
    """A configuration free in ``scene`` (None after many tries: a scene too full)."""
    low = np.maximum(robot.q_min, -SAMPLE_RANGE)
    high = np.minimum(robot.q_max, SAMPLE_RANGE)
    for _ in range(500):
        if sampling == "joint":
            q = rng.uniform(low, high)
        else:
            q = task_configuration(rng, robot)
            if q is None:
                continue
        if not scene.collides(q):
            return q
    return None


def task_configuration(rng: np.random.Generator, robot: RobotModel) -> np.ndarray | None:
    """The IK from home of a random TCP pose over the table, pointing down (None: no IK)."""
    position = [rng.uniform(*r) for r in TCP_REGION]
    heading = rng.uniform(-math.pi, math.pi)
    tilt_axis = rng.uniform(-math.pi, math.pi)
    rotation = (
        geometry.axis_angle((math.cos(tilt_axis), math.sin(tilt_axis), 0.0), rng.uniform(0, TILT))
        @ geometry.axis_angle((1, 0, 0), math.pi)
        @ geometry.axis_angle((0, 0, 1), heading)
    )
    result = solve_ik(robot, geometry.transform(rotation, position), robot.home, restarts=0)
    return result.q if result.success else None


def generate(
    name: str, robot: RobotModel, rc: RobotCollision, count: int, seed: int, sampling: str
) -> tuple[list[World], list[Problem]]:
    """``count`` blocked transfers of ``robot`` in generated scenes (seeded)."""
    rng = np.random.default_rng([seed, ROBOTS.index(name)])
    worlds: list[World] = []
    problems: list[Problem] = []
    while len(problems) < count:
        bodies = [TABLE] + [random_box(rng, k) for k in range(rng.integers(BOXES[0], BOXES[1] + 1))]
        scene = MotionScene(rc, np.eye(4), bodies, width=WIDTH)
        found: list[Problem] = []
        for _ in range(50 * PROBLEMS_PER_SCENE):
            if len(found) == min(PROBLEMS_PER_SCENE, count - len(problems)):
                break
            start = free_configuration(rng, robot, scene, sampling)
            goal = free_configuration(rng, robot, scene, sampling)
            if start is None or goal is None:
                break
            if any(scene.collides(q) for q in through([start, goal])):  # blocked
                found.append(Problem(name, len(worlds), start, goal))
        if found:
            worlds.append(World(bodies, scene, MeshCheck(robot, rc, bodies)))
            problems.extend(found)
    return worlds, problems


def timed(planner: Callable[..., Outcome], *args: Any) -> Outcome:
    """``planner``'s outcome with its wall time, no collector pass inside."""
    gc.collect()
    gc.disable()
    try:
        t0 = time.perf_counter()
        outcome = planner(*args)
        outcome.seconds = time.perf_counter() - t0
    finally:
        gc.enable()
    if outcome.seconds > TIME_LIMIT:
        outcome.solved = False
        outcome.error = outcome.error or f"over {TIME_LIMIT:g} s"
    return outcome


def pbd_planner(robot: RobotModel, scene: MotionScene, p: Problem, seed: int) -> Outcome:
    """pbd: plan_transfer, then the trajectory the arm controller would track."""
    try:
        plan = plan_transfer(scene, p.start, p.goal, seed=seed)
    except NoPath as exc:
        return Outcome(False, 0.0, error=str(exc))
    trajectory = time_parameterize(robot, plan.waypoints, tcp_limits=TCP_LIMITS)
    return Outcome(True, 0.0, plan.waypoints, trajectory.duration)


def ompl_planner(
    robot: RobotModel, scene: MotionScene, p: Problem, seed: int, limit: float = TIME_LIMIT
) -> Outcome:
    """OMPL 2.0: RRT-Connect over scene.collides, simplified, then the same trajectory
    (``seed`` unused: OMPL seeds once per process)."""
    import ompl.base as ob
    import ompl.geometric as og

    n = robot.nq
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for i in range(n):
        bounds.setLow(i, float(robot.q_min[i]))
        bounds.setHigh(i, float(robot.q_max[i]))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    collides = scene.collides
    ss.setStateValidityChecker(lambda s: not collides(np.fromiter((s[i] for i in range(n)), float)))
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(RESOLUTION / space.getMaximumExtent())
    start, goal = space.allocState(), space.allocState()
    for i in range(n):
        start[i], goal[i] = float(p.start[i]), float(p.goal[i])
    ss.setStartAndGoalStates(start, goal)
    ss.setPlanner(og.RRTConnect(si))
    ss.solve(limit)
    if not ss.haveExactSolutionPath():
        return Outcome(False, 0.0, error=str(ss.getLastPlannerStatus()))
    ss.simplifySolution()
    path = ss.getSolutionPath()
    waypoints = [np.array([s[i] for i in range(n)]) for s in path.getStates()]
    waypoints[0], waypoints[-1] = p.start, p.goal
    trajectory = time_parameterize(robot, waypoints, tcp_limits=TCP_LIMITS)
    return Outcome(True, 0.0, waypoints, trajectory.duration)


PLANNERS: dict[str, Callable[[RobotModel, MotionScene, Problem, int], Outcome]] = {
    "pbd": pbd_planner,
    "ompl": ompl_planner,
}


def reason(error: str) -> str:
    """A failure's cause without the problem's particulars (the planner's own words)."""
    if error.endswith(")") and "(" in error:
        return error.rsplit("(", 1)[-1].rstrip(")")
    return error


def _median(values: list[float], digits: int = 3) -> float | None:
    return round(float(np.median(values)), digits) if values else None


def summary(outcomes: list[Outcome]) -> dict[str, Any]:
    """Solved share, times over every problem, re-check counts, path figures."""
    ms = np.array([o.seconds for o in outcomes]) * 1e3
    solved = [o for o in outcomes if o.solved]
    reasons: dict[str, int] = {}
    for o in outcomes:
        if not o.solved:
            reasons[reason(o.error)] = reasons.get(reason(o.error), 0) + 1
    return {
        "problems": len(outcomes),
        "solved": len(solved),
        "solved_rate": round(len(solved) / len(outcomes), 4),
        "median_ms": round(float(np.median(ms)), 2),
        "p95_ms": round(float(np.percentile(ms, 95)), 2),
        "max_ms": round(float(ms.max()), 2),
        "solved_median_ms": _median([o.seconds * 1e3 for o in solved], 2),
        "solved_p95_ms": round(float(np.percentile([o.seconds for o in solved], 95)) * 1e3, 2)
        if solved
        else None,
        "colliding_states": sum(o.colliding_states for o in solved),
        "paths_with_colliding_states": sum(o.colliding_states > 0 for o in solved),
        "checked_states": sum(o.checked_states for o in solved),
        "median_waypoints": _median([len(o.waypoints) for o in solved], 1),
        "median_path_rad": _median([_length(o.waypoints) for o in solved]),
        "median_trajectory_s": _median([o.duration_s for o in solved]),
        "failures": dict(sorted(reasons.items(), key=lambda kv: -kv[1])),
    }


def _length(waypoints: list[np.ndarray]) -> float:
    return float(sum(np.linalg.norm(b - a) for a, b in itertools.pairwise(waypoints)))


def run_robot(
    name: str, count: int, seed: int, sampling: str
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Both planners on ``count`` blocked transfers of one robot: summaries and set-up."""
    robot = RobotModel.builtin(name)
    t0 = time.perf_counter()
    rc = robot_collision(robot, tool())
    collision_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    worlds, problems = generate(name, robot, rc, count + 1, seed, sampling)
    generate_s = time.perf_counter() - t0
    warm, problems = problems[0], problems[1:]
    for planner in PLANNERS.values():  # imports, URDF readings, first-call costs
        planner(robot, worlds[warm.scene_index].scene, warm, seed)
    outcomes: dict[str, list[Outcome]] = {k: [] for k in PLANNERS}
    for k, p in enumerate(problems):
        world = worlds[p.scene_index]
        order = list(PLANNERS) if k % 2 == 0 else list(reversed(PLANNERS))
        for key in order:
            o = timed(PLANNERS[key], robot, world.scene, p, seed + k)
            if o.solved:
                o.colliding_states, o.checked_states = world.check.colliding(o.waypoints)
            outcomes[key].append(o)
    pbd_failed = [p for p, o in zip(problems, outcomes["pbd"], strict=True) if not o.solved]
    reference = sum(
        ompl_planner(robot, worlds[p.scene_index].scene, p, 0, REFERENCE_TIME).solved
        for p in pbd_failed
    )
    pairs = list(zip(outcomes["pbd"], outcomes["ompl"], strict=True))
    # the re-check sees what the scene sees: the blocked straight lines, bar hull-only ones
    lines_flagged = sum(
        worlds[p.scene_index].check.colliding([p.start, p.goal])[0] > 0 for p in problems
    )
    check = worlds[0].check
    setup = {
        "scenes": len(worlds),
        "boxes_per_scene_median": float(np.median([len(w.bodies) - 1 for w in worlds])),
        "robot_collision_build_s": round(collision_s, 3),
        "problem_generation_s": round(generate_s, 2),
        "independent_model": {
            "urdf_collision_objects": len(rc.names) - len(rc.tool),
            "of_them_bvh_meshes": check.meshes,
            "tool": f"hand and finger boxes at {WIDTH * 1000:.0f} mm opening (as the scene)",
            "self_pairs": len(rc.self_pairs),
            "flags_the_blocked_straight_lines": f"{lines_flagged}/{len(problems)}",
        },
        "pbd_failed_ompl_solved": sum(not a.solved and b.solved for a, b in pairs),
        "ompl_failed_pbd_solved": sum(a.solved and not b.solved for a, b in pairs),
        "unsolved_by_both": sum(not a.solved and not b.solved for a, b in pairs),
        f"pbd_failures_with_a_path_in_{REFERENCE_TIME:g}s_of_ompl": reference,
    }
    return {k: summary(v) for k, v in outcomes.items()}, setup


def validate_wall_s(runs: int) -> float | None:
    """Median wall time of ``pbd validate`` of the stacking task on the sim cell, s."""
    if runs <= 0:
        return None
    pbd = Path(sys.executable).parent / "pbd"
    argv = [str(pbd), "validate", str(TASK), "--cell", str(CELL)]
    subprocess.run(argv, check=True, capture_output=True, cwd=ROOT)  # file cache, bytecode
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        subprocess.run(argv, check=True, capture_output=True, cwd=ROOT)
        times.append(time.perf_counter() - t0)
    return round(statistics.median(times), 3)


def bars_met(figures: dict[str, Any]) -> dict[str, bool]:
    """pbd's figures against the bars (DESIGN.md, collision and planning)."""
    return {
        "solved_rate_ge_0.99": figures["solved_rate"] >= BARS["solved_rate_ge"],
        "median_le_5ms": figures["median_ms"] <= BARS["median_ms_le"],
        "p95_le_50ms": figures["p95_ms"] <= BARS["p95_ms_le"],
        "zero_colliding_states": figures["colliding_states"] == BARS["colliding_states"],
    }


def run(problems: int, seed: int, sampling: str, validate_runs: int) -> dict[str, Any]:
    """The whole benchmark, one process."""
    import ompl.util as ou

    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    ou.RNG.setSeed(seed + 1)  # OMPL seeds once per process
    result: dict[str, Any] = {
        "benchmark": "planning",
        "problem": (
            f"blocked transfers: table + {BOXES[0]}-{BOXES[1]} random boxes "
            f"({BOX_SIZE[0] * 100:.0f}-{BOX_SIZE[1] * 100:.0f} cm), free start and goal "
            "whose straight joint line collides"
        ),
        "sampling": {
            "task": "IK from home of random TCP poses over the table, down within "
            f"{math.degrees(TILT):.0f} deg",
            "joint": f"uniform in the joint limits within +-{SAMPLE_RANGE:.2f} rad",
        }[sampling],
        "seed": seed,
        "time_limit_s": TIME_LIMIT,
        "times_over": "every problem (a failure counts at the time it took)",
        "timed": "plan (the planner's set-up, search, shortcutting or simplification, "
        "pbd's own check of the path) + time parameterization",
        "recheck": f"URDF collision meshes as BVH triangle meshes + tool boxes, at "
        f"{RESOLUTION} rad",
        "peer": f"OMPL {version('ompl')} RRTConnect + simplifySolution over scene.collides",
        "pbd_planner": f"roboplan {version('roboplan')} RRT-Connect + PathShortcutter",
        "robots": {},
    }
    for name in ROBOTS:
        figures, setup = run_robot(name, problems, seed, sampling)
        result["robots"][name] = figures | {"setup": setup}
        print(f"{name} done", file=sys.stderr, flush=True)
    result["validate_wafer_s"] = validate_wall_s(validate_runs)
    result["bars"] = BARS
    result["bars_met"] = {n: bars_met(r["pbd"]) for n, r in result["robots"].items()}
    result["meets_bars"] = all(all(m.values()) for m in result["bars_met"].values())
    result["machine"] = {
        "python": platform.python_version(),
        "processor": platform.machine(),
        "cpus": os.cpu_count(),
        "load_average_1min": round(os.getloadavg()[0], 2),
        "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS"),
    }
    return result


def lines(result: dict[str, Any]) -> Iterator[str]:
    """The human-readable summary."""
    for name, robot in result["robots"].items():
        for key in PLANNERS:
            r = robot[key]
            yield (
                f"{name:6} {key:5} solved {r['solved']}/{r['problems']} "
                f"({r['solved_rate']:.1%}), median {r['median_ms']:.1f} ms, p95 "
                f"{r['p95_ms']:.1f} ms, max {r['max_ms']:.0f} ms, colliding states "
                f"{r['colliding_states']} of {r['checked_states']}"
            )
            for why, n in r["failures"].items():
                yield f"{'':13}{n} x {why}"
    yield f"pbd validate (stacking task, sim cell): {result['validate_wafer_s']} s"
    yield f"meets bars: {result['meets_bars']} {json.dumps(result['bars_met'])}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print the JSON result")
    parser.add_argument("--problems", type=int, default=100, help="per robot")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--sampling", choices=("task", "joint"), default="task")
    parser.add_argument("--validate-runs", type=int, default=3, help="0 skips pbd validate")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args()
    result = run(args.problems, args.seed, args.sampling, args.validate_runs)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n", encoding="utf-8")
    print(json.dumps(result, indent=1) if args.json else "\n".join(lines(result)), flush=True)
    # OMPL's nanobind objects outlive the interpreter's teardown and report leaks on exit
    sys.stderr.flush()
    os._exit(0)


if __name__ == "__main__":
    main()
