"""A corner between two motions, rounded: how a motion passes a via-point without
stopping there (as a UR program's blend radius).

Between two straight TCP lines (:func:`round_corner`):

The TCP leaves the first line ``radius`` before the corner and joins the second
``radius`` after it, along a quintic tangent to both lines where it leaves and joins
them, with no curvature there: the acceleration across the path rises from nothing as
the TCP enters the curve rather than stepping. The orientation turns as each line
turns it, and in the curve from one line's to the other's at a rate that starts as the
first line's and ends as the second's (a cubic in the turned angle): a retreat that
does not turn into a transfer that does begins turning smoothly, not at once. The
whole path is given at even steps of its length (as a line's), so a profile along it
runs at the TCP's limits everywhere but in the curve.

Where either motion is a joint motion (:func:`round_joint_corner`), the same quintic in
joint space: from the point of the first motion's joint path ``radius`` of TCP travel
before the corner to the point of the second's as far after it, tangent to both paths,
so each motion keeps its own path up to the curve; the curve's points as far apart as
the paths' beside it (a spline through them then runs at one rate along all three).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from pbd.geometry import Matrix, interpolate
from pbd.motion.paths import CARTESIAN_STEP

SMALLEST_RADIUS = 0.002
"""A corner rounded less than this (m) is not worth it: the arm stops there."""
CURVE_SAMPLES = 400
"""Samples of the quintic its length is measured on."""


@dataclass(frozen=True)
class RoundedCorner:
    """TCP poses (base frame) along line, curve, line at even steps of the length."""

    poses: np.ndarray
    """(n + 1, 4, 4), the first where the arm is, the last the second line's end."""
    enters: float
    """Where the curve begins, in steps from the first pose."""
    leaves: float
    """Where it ends, in steps."""


def round_corner(start: Matrix, corner: Matrix, end: Matrix, radius: float) -> RoundedCorner | None:
    """The path from ``start`` (on the line into ``corner``) to ``end`` (the second line's
    end) rounded within ``radius`` of the corner; the radius shrinks to what is left of the
    first line and half the second. None where there is too little to round."""
    p0, pc, p1 = start[:3, 3], corner[:3, 3], end[:3, 3]
    into, out = pc - p0, p1 - pc
    first, second = float(np.linalg.norm(into)), float(np.linalg.norm(out))
    r = min(radius, first, second / 2)
    if r < SMALLEST_RADIUS:
        return None
    d_in, d_out = into / first, out / second
    enter_f, leave_f = 1.0 - r / first, r / second
    entry = interpolate(start, corner, np.array([enter_f]))[0]
    exit_ = interpolate(corner, end, np.array([leave_f]))[0]
    u = np.linspace(0.0, 1.0, CURVE_SAMPLES + 1)
    curve = _quintic(entry[:3, 3], exit_[:3, 3], d_in, d_out, u)
    arcs = _travel(curve)
    lengths = [first - r, float(arcs[-1]), second - r]
    turning = _turning(start, corner, end, entry, exit_, first, second, lengths[1])
    total = sum(lengths)
    n = max(2, int(np.ceil(total / CARTESIAN_STEP)))
    step = total / n
    poses = np.empty((n + 1, 4, 4))
    for k, at in enumerate(np.linspace(0.0, total, n + 1)):
        if at <= lengths[0]:
            poses[k] = interpolate(start, entry, np.array([at / max(lengths[0], 1e-12)]))[0]
        elif at <= lengths[0] + lengths[1]:
            along = at - lengths[0]
            pose = interpolate(entry, exit_, np.array([turning(along / lengths[1])]))[0]
            pose[:3, 3] = _point_at(curve, arcs, along)
            poses[k] = pose
        else:
            f = (at - lengths[0] - lengths[1]) / max(lengths[2], 1e-12)
            poses[k] = interpolate(exit_, end, np.array([min(f, 1.0)]))[0]
    poses[0], poses[-1] = start, end
    return RoundedCorner(poses, lengths[0] / step, (lengths[0] + lengths[1]) / step)


def round_joint_corner(
    before: np.ndarray,
    after: np.ndarray,
    tcp: Callable[[np.ndarray], np.ndarray],
    radius: float,
) -> tuple[np.ndarray, int, int] | None:
    """The joint path from ``before[0]`` (where the arm is; ``before`` runs densely to the
    corner) on along ``after`` (densely from the corner), its corner rounded within
    ``radius`` of TCP travel (``tcp``: a configuration's TCP position), and where the curve
    begins and ends in it; None where there is too little to round."""
    to_corner = _travel(np.array([tcp(q) for q in before[::-1]]))[::-1]
    from_corner = _travel(np.array([tcp(q) for q in after]))
    r = min(radius, float(to_corner[0]), float(from_corner[-1]) / 2)
    if r < SMALLEST_RADIUS or len(before) < 2 or len(after) < 2:
        return None
    enter = int(np.flatnonzero(to_corner >= r)[-1])
    leave = int(np.flatnonzero(from_corner >= r)[0])
    q_in, q_out = before[enter], after[leave]
    d_in = before[min(enter + 1, len(before) - 1)] - before[max(enter - 1, 0)]
    d_out = after[min(leave + 1, len(after) - 1)] - after[leave - 1]
    d_in, d_out = d_in / np.linalg.norm(d_in), d_out / np.linalg.norm(d_out)
    beside = [-np.diff(to_corner)[max(enter - 1, 0) : enter + 1], np.diff(from_corner)]
    step = float(np.mean(np.concatenate([beside[0], beside[1][leave - 1 : leave + 1]])))
    dense = np.linspace(0.0, 1.0, CURVE_SAMPLES + 1)
    arcs = _travel(np.array([tcp(q) for q in _quintic(q_in, q_out, d_in, d_out, dense)]))
    n = max(4, int(np.ceil(arcs[-1] / max(step, 1e-6))))
    even = np.interp(np.linspace(0.0, arcs[-1], n + 1), arcs, dense)  # even steps of the TCP
    curve = _quintic(q_in, q_out, d_in, d_out, even)
    points = np.vstack([before[: enter + 1], curve[1:-1], after[leave:]])
    return _even(points, tcp, (enter, enter + n))


def _even(
    points: np.ndarray, tcp: Callable[[np.ndarray], np.ndarray], curve: tuple[int, int]
) -> tuple[np.ndarray, int, int]:
    """``points`` again at even steps of the TCP's travel along them (the joint paths on
    either side of the curve step unevenly: a spline through them would speed the TCP up
    and slow it down at one rate of its parameter), and where the curve now begins and
    ends."""
    travel = _travel(np.array([tcp(q) for q in points]))
    n = max(2, int(np.ceil(travel[-1] / float(np.median(np.diff(travel))))))
    at = np.linspace(0.0, travel[-1], n + 1)
    index = np.arange(len(points), dtype=float)
    where = np.interp(at, travel, index)
    lo = np.minimum(np.floor(where).astype(int), len(points) - 2)
    f = (where - lo)[:, None]
    even = points[lo] * (1 - f) + points[lo + 1] * f
    enters, leaves = (float(np.interp(travel[i], at, np.arange(n + 1))) for i in curve)
    return even, math.floor(enters), math.ceil(leaves)


def _travel(points: np.ndarray) -> np.ndarray:
    """The distance along ``points`` from the first to each."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])


def _turning(
    start: Matrix,
    corner: Matrix,
    end: Matrix,
    entry: Matrix,
    exit_: Matrix,
    first: float,
    second: float,
    arc: float,
):
    """The share of the turn from ``entry``'s orientation to ``exit_``'s at a share of the
    curve's length: a cubic whose rate at both ends is each line's turning rate (about
    the curve's turn axis)."""
    turn = _world_rotvec(entry, exit_)
    angle = float(np.linalg.norm(turn))
    if angle < 1e-9:
        return lambda u: u
    axis = turn / angle
    m0 = float(_world_rotvec(start, corner) @ axis) / first * arc / angle
    m1 = float(_world_rotvec(corner, end) @ axis) / second * arc / angle

    def share(u: float) -> float:
        return (u**3 - 2 * u**2 + u) * m0 + (-2 * u**3 + 3 * u**2) + (u**3 - u**2) * m1

    return share


def _world_rotvec(a: Matrix, b: Matrix) -> np.ndarray:
    """The rotation from ``a``'s orientation to ``b``'s as a vector in the world frame."""
    return a[:3, :3] @ Rotation.from_matrix(a[:3, :3].T @ b[:3, :3]).as_rotvec()


def _quintic(
    a: np.ndarray, b: np.ndarray, d_in: np.ndarray, d_out: np.ndarray, u: np.ndarray
) -> np.ndarray:
    """Points at ``u`` of the quintic from ``a`` heading ``d_in`` to ``b`` heading
    ``d_out``, unbent at both ends (tangents as long as the chord, no second derivative)."""
    chord = float(np.linalg.norm(b - a))
    u = u[:, None]
    return (
        (1 - 10 * u**3 + 15 * u**4 - 6 * u**5) * a
        + (u - 6 * u**3 + 8 * u**4 - 3 * u**5) * chord * d_in
        + (-4 * u**3 + 7 * u**4 - 3 * u**5) * chord * d_out
        + (10 * u**3 - 15 * u**4 + 6 * u**5) * b
    )


def _point_at(curve: np.ndarray, arcs: np.ndarray, along: float) -> np.ndarray:
    """The curve's point ``along`` metres of its length from its start."""
    i = int(np.clip(np.searchsorted(arcs, along) - 1, 0, len(arcs) - 2))
    f = (along - arcs[i]) / max(arcs[i + 1] - arcs[i], 1e-15)
    return curve[i] + min(max(f, 0.0), 1.0) * (curve[i + 1] - curve[i])
