"""The joint configurations a motion passes through, sampled densely enough to check.

Two kinds of motion, as the run makes them:

- a **transfer** is a joint-space motion (a straight line in joint space, or the
  planner's path through waypoints): :func:`joint_line` samples it so that no
  joint moves more than ``resolution`` rad between samples;
- an **approach or retreat** is a straight TCP line (what was taught):
  :func:`cartesian_line` follows it with the same IK the run's goals are solved
  with, seeded at each sample by the one before, so the arm keeps its posture as
  the differential IK keeps it.

With :data:`RESOLUTION` = 0.01 rad, a point of the Panda 1 m from a joint moves at
most 10 mm between samples (the whole arm's reach is 0.855 m): what a check can miss
is a sliver thinner than that.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from pbd.control.reach import solve_ik
from pbd.control.robot import RobotModel
from pbd.geometry import Matrix, interpolate, rotation_angle

RESOLUTION = 0.01
"""Largest joint step between two checked configurations, rad."""
CARTESIAN_STEP = 0.005
"""Largest TCP step along an approach or retreat between two solved samples, m."""
CARTESIAN_ROTATION_STEP = 0.02
"""Largest TCP rotation between two solved samples, rad."""
LINE_POSITION_TOLERANCE = 1e-5
"""How close each solved sample of a line is to the line, m: its end is where a grasp
closes or a place opens, and placements are measured to a tenth of a millimetre."""
LINE_ROTATION_TOLERANCE = 1e-4
"""How close each solved sample's orientation is to the line's, rad."""


def joint_line(q0: np.ndarray, q1: np.ndarray, resolution: float = RESOLUTION) -> np.ndarray:
    """Configurations from ``q0`` to ``q1`` (both included), no joint step over ``resolution``."""
    q0, q1 = np.asarray(q0, dtype=float), np.asarray(q1, dtype=float)
    steps = max(1, int(np.ceil(float(np.max(np.abs(q1 - q0))) / resolution)))
    return q0 + np.linspace(0.0, 1.0, steps + 1)[:, None] * (q1 - q0)


def through(waypoints: Sequence[np.ndarray], resolution: float = RESOLUTION) -> np.ndarray:
    """A path through ``waypoints`` sampled at ``resolution`` (each waypoint included)."""
    parts = [joint_line(a, b, resolution)[:-1] for a, b in itertools.pairwise(waypoints)]
    return np.vstack([*parts, np.asarray(waypoints[-1], dtype=float)[None, :]])


@dataclass(frozen=True)
class CartesianPath:
    """An approach or retreat solved in joints; ``reached`` False when a sample had no IK.

    ``waypoints``: the solved configurations, one every :data:`CARTESIAN_STEP` (what the
    arm is sent through); ``q``: the same path sampled at the check's resolution."""

    waypoints: list[np.ndarray]
    q: np.ndarray
    reached: bool
    miss_m: float = 0.0
    miss_rad: float = 0.0


def cartesian_line(
    robot: RobotModel,
    base_T_start: Matrix,
    base_T_end: Matrix,
    q_start: np.ndarray,
    resolution: float = RESOLUTION,
) -> CartesianPath:
    """The joints of a straight TCP line from ``base_T_start`` to ``base_T_end`` (base frame),
    starting at ``q_start`` (the arm's configuration at the start)."""
    travel = float(np.linalg.norm(base_T_end[:3, 3] - base_T_start[:3, 3]))
    turn = rotation_angle(base_T_start[:3, :3], base_T_end[:3, :3])
    n = max(1, int(np.ceil(max(travel / CARTESIAN_STEP, turn / CARTESIAN_ROTATION_STEP))))
    targets = interpolate(base_T_start, base_T_end, np.linspace(0.0, 1.0, n + 1)[1:])
    return cartesian_path(robot, targets, q_start, resolution)


def cartesian_path(
    robot: RobotModel,
    targets: Sequence[Matrix] | np.ndarray,
    q_start: np.ndarray,
    resolution: float = RESOLUTION,
) -> CartesianPath:
    """The joints of a TCP path through ``targets`` (base frame, each a small step from the
    one before; the first a step from where the arm is), from ``q_start``: each solved
    with the IK seeded at the one before."""
    q = np.asarray(q_start, dtype=float)
    solved = [q]
    for target in targets:
        result = solve_ik(
            robot,
            target,
            q,
            restarts=0,
            max_step=0.1,
            position_tolerance=LINE_POSITION_TOLERANCE,
            rotation_tolerance=LINE_ROTATION_TOLERANCE,
        )
        if not result.success:
            return CartesianPath(
                solved,
                through(solved, resolution),
                False,
                result.position_error,
                result.rotation_error,
            )
        solved.append(result.q)
        q = result.q
    return CartesianPath(solved, through(solved, resolution), True)
