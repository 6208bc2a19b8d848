"""The safety filter every TCP motion passes: speed, workspace box, acceleration.

One filter serves teleoperation (after the multiplexer picks a source) and
autonomous goals (after the task-space PID, inside the arm's control step),
so no motion of a run bypasses it. Positions and twists are in the frame the
box is given in (the multiplexer's base frame, the cell's world frame).

- speed: one common scale factor on the linear and on the angular part
  (the direction is kept);
- workspace box: towards a wall at distance ``d`` the speed is at most
  ``sqrt(2 a d)`` and ``d / dt``, so the TCP brakes at the wall and never crosses it;
- acceleration: the output moves towards the desired twist by at most
  ``a dt`` per step, so a new goal or a stop changes velocity smoothly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from pbd.control.kernel_arrays import c_float64

Vector = NDArray[np.float64]


@dataclass(frozen=True)
class SafetyLimits:
    """TCP limits (m, m/s, m/s², m/s³, rad/s, rad/s²); the box is in the filter's frame."""

    workspace_min: tuple[float, float, float] = (-0.9, -0.9, 0.0)
    workspace_max: tuple[float, float, float] = (0.9, 0.9, 1.2)
    max_linear_speed: float = 0.25
    max_angular_speed: float = 1.0
    max_linear_accel: float = 2.0
    max_angular_accel: float = 8.0
    max_linear_jerk: float = 50.0

    def __post_init__(self) -> None:
        if any(lo >= hi for lo, hi in zip(self.workspace_min, self.workspace_max, strict=True)):
            raise ValueError("workspace_min must be below workspace_max on every axis")
        values = (
            self.max_linear_speed,
            self.max_angular_speed,
            self.max_linear_accel,
            self.max_angular_accel,
            self.max_linear_jerk,
        )
        if min(values) <= 0:
            raise ValueError("speed and acceleration limits must be positive")

    def contains(self, position: Vector, margin: float = 0.0) -> bool:
        """Whether a point lies inside the box (shrunk by ``margin``)."""
        p = np.asarray(position, dtype=float)
        lo = np.asarray(self.workspace_min) + margin
        hi = np.asarray(self.workspace_max) - margin
        return bool(np.all(p >= lo) and np.all(p <= hi))


class SafetyFilter:
    """Turns a desired TCP twist into one within the limits, step by step.

    The per-step filter is a compiled kernel (:func:`_filter_twist`): on 6-vectors at
    500-1000 Hz, numpy's per-call overhead or Python float code would cost more than
    the arithmetic. :meth:`scale` runs a few times per goal and stays Python.
    """

    def __init__(self, limits: SafetyLimits) -> None:
        self.limits = limits
        self._lo = tuple(float(v) for v in limits.workspace_min)
        self._hi = tuple(float(v) for v in limits.workspace_max)
        self._box = np.array([self._lo, self._hi])
        self._rates = np.array(
            [
                limits.max_linear_speed,
                limits.max_angular_speed,
                limits.max_linear_accel,
                limits.max_angular_accel,
            ]
        )
        self._output = np.zeros(6)

    def reset(self, twist: Vector | None = None) -> None:
        """The twist the next output starts from (default: at rest)."""
        self._output[:] = 0.0 if twist is None else np.asarray(twist, dtype=float)

    def wall_bounds(self, position: Vector, dt: float) -> tuple[list[float], list[float]]:
        """Largest linear speed (m/s) allowed towards the low and the high wall of each axis."""
        a2 = 2.0 * self.limits.max_linear_accel
        lows, highs = [], []
        for p, lo, hi in zip(position.tolist(), self._lo, self._hi, strict=True):
            d_lo, d_hi = max(p - lo, 0.0), max(hi - p, 0.0)
            lows.append(min(math.sqrt(a2 * d_lo), d_lo / dt))
            highs.append(min(math.sqrt(a2 * d_hi), d_hi / dt))
        return lows, highs

    def __call__(self, desired: Vector, position: Vector, dt: float) -> Vector:
        """The twist to command: speed limit, box, then the acceleration limit."""
        _filter_twist(
            c_float64(desired), c_float64(position), self._box, self._rates, dt, self._output
        )
        return self._output.copy()

    def scale(self, twist: Vector, position: Vector, dt: float, fraction: float = 1.0) -> float:
        """Factor in [0, 1] that brings a twist within the speed and box limits.

        For motions computed in joint space (a joint move): scaling every joint
        velocity by it keeps the path and respects the TCP limits, of which a
        slow move asks only ``fraction``.
        """
        lim = self.limits
        vx, vy, vz, wx, wy, wz = (float(v) for v in twist)
        lin = math.sqrt(vx * vx + vy * vy + vz * vz)
        ang = math.sqrt(wx * wx + wy * wy + wz * wz)
        s = 1.0
        max_lin, max_ang = lim.max_linear_speed * fraction, lim.max_angular_speed * fraction
        if lin > max_lin:
            s = max_lin / lin
        if ang > max_ang:
            s = min(s, max_ang / ang)
        v_lo, v_hi = self.wall_bounds(position, dt)
        for v, lo, hi in zip((vx, vy, vz), v_lo, v_hi, strict=True):
            bound = hi if v > 0 else lo
            if abs(v * s) > bound:
                s = bound / abs(v)
        return max(0.0, min(1.0, s))


@njit(cache=True)
def _filter_twist(
    desired: Vector, position: Vector, box: Vector, rates: Vector, dt: float, out: Vector
) -> None:
    """One step of the filter: ``out`` (the last command) moves to the limited twist.

    ``box`` is ``[workspace_min, workspace_max]``; ``rates`` is the linear and angular
    speed, then the linear and angular acceleration limit.
    """
    lin = math.sqrt(desired[0] ** 2 + desired[1] ** 2 + desired[2] ** 2)
    ang = math.sqrt(desired[3] ** 2 + desired[4] ** 2 + desired[5] ** 2)
    k = 1.0  # one factor for both parts: the direction is kept
    if lin > rates[0]:
        k = rates[0] / lin
    if ang * k > rates[1]:
        k = rates[1] / ang
    wanted = desired * k
    v_lo, v_hi = np.empty(3), np.empty(3)
    a2 = 2.0 * rates[2]
    for i in range(3):  # towards a wall d away: at most sqrt(2 a d) and d / dt
        d_lo, d_hi = max(position[i] - box[0, i], 0.0), max(box[1, i] - position[i], 0.0)
        v_lo[i] = min(math.sqrt(a2 * d_lo), d_lo / dt)
        v_hi[i] = min(math.sqrt(a2 * d_hi), d_hi / dt)
        wanted[i] = min(max(wanted[i], -v_lo[i]), v_hi[i])
    for start in (0, 3):
        step = rates[2 + start // 3] * dt
        d0, d1, d2 = (
            wanted[start] - out[start],
            wanted[start + 1] - out[start + 1],
            wanted[start + 2] - out[start + 2],
        )
        norm = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        r = step / norm if norm > step else 1.0
        out[start] += d0 * r
        out[start + 1] += d1 * r
        out[start + 2] += d2 * r
    for i in range(3):  # the rate limit may lag a wall constraint; the box wins
        out[i] = min(max(out[i], -v_lo[i]), v_hi[i])
