"""A collision-free joint path where the straight joint motion is blocked.

RRT-Connect then shortcutting, both from ``roboplan`` (Pinocchio and Coal underneath,
all in C++). Chosen over OMPL 2.0 after measuring both over the same collision checker
(``python benchmarks/planning.py --json``, BENCHMARKS.md: 100 blocked Panda transfers
among 1-10 boxes, median 17.2 ms against OMPL's 60.1 ms, whose validity test is a
Python callback; UR5e 11.2 ms against 77.4 ms; no colliding state against OMPL's 4).

roboplan plans in its own copy of the scene (a mirror built from the same bodies and
the same checked pairs, its world bodies grown by a margin (:data:`MARGINS`) because it
checks the links' meshes where :mod:`.scene` checks their hulls, and checks its motions
coarser); every path it returns is checked again in the scene itself at
:data:`~.paths.RESOLUTION`, and a path that fails that check is planned again. What
leaves here has passed the scene's own check.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from pbd.motion.paths import RESOLUTION, through
from pbd.motion.scene import Contact, MotionScene
from pbd.motion.shapes import Box, Cylinder, Shape

MARGINS = (0.01, 0.004, 0.0)
"""How much larger the planner's copy of each world body is, m, tried in turn: the
largest that leaves the start and the goal free (a motion starting beside the table
or an obstacle must start there)."""
COARSE_MARGIN = 0.004
"""From this margin up, the planner checks its motions every :data:`MIRROR_STEP` (the
margin stands behind the coarse step); below it, at the scene's resolution."""
MIRROR_STEP = 0.05
"""Joint step of the planner's own collision checks with a margin, rad."""
ATTEMPTS_PER_MARGIN = 2
"""Plans tried at each margin (other seeds) before the next, smaller one."""
SHORTCUTS = 50
"""Shortcutting iterations: roboplan's default, 100, doubles their time for little gain;
25 saved 2 ms a plan and cost 6 % longer motions (median 6.3 s against 5.9 s of
trajectory, benchmarks/planning.py, Panda)."""
PLANNING_TIME = 1.0
"""Longest one attempt may search, s."""
GROUP = "arm"


class NoPath(Exception):
    """No collision-free path was found; the message says why."""


@dataclass(frozen=True)
class Plan:
    """A path through ``waypoints`` (joint configurations, start and goal included)."""

    waypoints: list[np.ndarray]
    planned: bool
    """False when the straight joint motion was free and nothing was planned."""
    blocked_by: Contact | None = None
    """What blocked the straight joint motion (None when it was free)."""


def plan_transfer(
    scene: MotionScene, q_start: np.ndarray, q_goal: np.ndarray, *, seed: int = 0
) -> Plan:
    """The straight joint motion if it is free, else a planned path; :class:`NoPath` if none."""
    q_start, q_goal = np.asarray(q_start, dtype=float), np.asarray(q_goal, dtype=float)
    for name, q in (("start", q_start), ("goal", q_goal)):
        found = scene.contact(q)
        if found is not None:
            raise NoPath(f"at the {name}, {found.describe()}")
    straight = through([q_start, q_goal])
    first = scene.first_colliding(straight)
    if first is None:
        return Plan([q_start, q_goal], planned=False)
    blocked = scene.deepest_from(straight, first)
    import roboplan.core as rc  # the planner loads only where a motion needs it
    import roboplan.rrt as rr

    last, attempt = "", 0
    for margin in MARGINS:
        mirror = _mirror(scene, margin)
        ends = [mirror.toFullJointPositions(GROUP, q) for q in (q_start, q_goal)]
        if any(mirror.hasCollisions(q) for q in ends):
            continue  # the start or the goal is nearer an obstacle than this margin
        step = MIRROR_STEP if margin >= COARSE_MARGIN else RESOLUTION
        for _ in range(ATTEMPTS_PER_MARGIN):
            options = rr.RRTOptions(
                group_name=GROUP,
                max_nodes=20000,
                collision_check_step_size=step,
                rrt_connect=True,
                max_planning_time=PLANNING_TIME,
            )
            rrt = rr.RRT(mirror, options)
            rrt.setRngSeed(seed + attempt)
            shortcut = rc.PathShortcuttingOptions(
                group_name=GROUP, max_step_size=step, seed=seed + attempt, max_iters=SHORTCUTS
            )
            attempt += 1
            try:
                path = rrt.plan(_configuration(scene, q_start), _configuration(scene, q_goal))
            except RuntimeError as exc:
                last = str(exc).strip().splitlines()[-1]
                continue
            found = rc.PathShortcutter(mirror, shortcut).shortcut(path).positions
            waypoints = [np.asarray(q, dtype=float) for q in found]
            waypoints[0], waypoints[-1] = q_start, q_goal
            miss = scene.first_colliding(through(waypoints))
            if miss is None:
                return Plan(waypoints, planned=True, blocked_by=blocked)
            last = "a planned path touched something between the planner's checks"
    raise NoPath(
        f"the straight motion is blocked ({blocked.describe()}) and no path around it was "
        f"found in {attempt} attempt(s) of {PLANNING_TIME:g} s" + (f" ({last})" if last else "")
    )


def _configuration(scene: MotionScene, q: np.ndarray):
    import roboplan.core as rc

    c = rc.JointConfiguration()
    c.joint_names = list(scene.robot.joint_names)
    c.positions = np.asarray(q, dtype=float)
    return c


def _mirror(scene: MotionScene, margin: float):
    """roboplan's scene with the same bodies and the same checked pairs as ``scene``
    (built once per scene and margin)."""
    cached = scene.derived.get(("roboplan", margin))
    if cached is not None:
        return cached
    import roboplan.core as rc

    robot = scene.robot
    assert robot.urdf is not None
    mirror = rc.Scene("pbd", _description(str(robot.urdf)))
    mirror.addGroup(GROUP, list(robot.joint_names))
    model = robot.model
    names = []
    for index, obj in enumerate(scene.geometry.geometryObjects):
        name = obj.name
        if ":" not in name:  # the robot's own links, loaded from the URDF
            names.append(model.frames[obj.parentFrame].name)
            continue
        grow = margin if name.startswith("world:") else 0.0
        joint_frame = model.names[obj.parentJoint] if obj.parentJoint > 0 else "universe"
        _add(mirror, name, joint_frame, scene.shapes[index], obj.placement.homogeneous, grow)
        names.append(name)
    checked = {frozenset((names[p.first], names[p.second])) for p in scene.geometry.collisionPairs}
    everything = sorted(set(names))
    off = [
        (a, b)
        for i, a in enumerate(everything)
        for b in everything[i + 1 :]
        if frozenset((a, b)) not in checked
    ]
    mirror.setCollisions(off, False)
    scene.derived[("roboplan", margin)] = mirror
    return mirror


@cache
def _description(urdf: str):
    """roboplan's reading of a URDF (6 ms; a Scene copies what it needs from it)."""
    import roboplan.core as rc

    return rc.loadUrdfSceneDescription(urdf, [str(Path(urdf).parent)])


def _add(mirror, name: str, frame: str, shape: Shape, placement: np.ndarray, grow: float) -> None:
    """Add ``shape`` (grown by ``grow`` on every side, a box or a cylinder) to roboplan's
    scene, fixed at ``placement`` in ``frame``."""
    import roboplan.core as rc

    colour = np.array([0.5, 0.5, 0.5, 1.0])
    if isinstance(shape, Box):
        box = rc.Box(*(s + 2 * grow for s in shape.size))
        mirror.addBoxGeometry(name, frame, box, placement, colour)
    elif isinstance(shape, Cylinder):
        cylinder = rc.Cylinder(shape.radius + grow, shape.length + 2 * grow)
        mirror.addCylinderGeometry(name, frame, cylinder, placement, colour)
    else:
        mesh = rc.Mesh(str(shape.path), np.array(shape.scale))
        mirror.addMeshGeometry(name, frame, mesh, placement, colour)
