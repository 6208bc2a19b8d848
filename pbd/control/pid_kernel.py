"""The task-space PID's arithmetic, compiled: pose error on SO(3) and the output twist.

On 6-vectors at 1 kHz, numpy's per-call overhead and Pinocchio's wrapper cost more
than the arithmetic (timed once inside the Franka link's cycle, the PID was its
largest part: ~21 µs of ~45 µs for the whole control law).
:class:`~pbd.control.pid.TaskSpacePID` keeps its mode switch and gain blending in
Python (a few scalar tests) and calls these two kernels for everything on vectors.
Cached beside this module and compiled by ``python -m pbd.control.warmup``, like the
other control kernels.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

NEAR_PI = 1e-2
"""Rotation angles within this of pi take the diagonal formula (the axis from
``R - R^T`` vanishes there)."""
SMALL_ANGLE = 1e-4
"""Below this angle ``theta / sin(theta)`` is taken from its Taylor series."""


@njit(cache=True)
def log3(r: np.ndarray, out: np.ndarray) -> None:
    """Write ``log(R)`` (axis times angle in [0, pi]) of the rotation ``r`` into ``out``."""
    cos_theta = (r[0, 0] + r[1, 1] + r[2, 2] - 1.0) / 2.0
    theta = math.acos(min(1.0, max(-1.0, cos_theta)))
    if theta >= math.pi - NEAR_PI:
        # R = cos I + sin [n]x + (1 - cos) n n^T: the axis from the symmetric part, led
        # by its largest component (its sign from R - R^T, whichever at exactly pi)
        k = 0
        if r[1, 1] > r[k, k]:
            k = 1
        if r[2, 2] > r[k, k]:
            k = 2
        one_minus_cos = 1.0 - cos_theta
        n_k = math.sqrt(max((r[k, k] - cos_theta) / one_minus_cos, 0.0))
        i, j = (k + 1) % 3, (k + 2) % 3
        if r[j, i] - r[i, j] < 0.0:  # 2 sin(theta) n_k
            n_k = -n_k
        scale = theta / (2.0 * one_minus_cos * n_k)
        out[k] = theta * n_k
        out[i] = (r[i, k] + r[k, i]) * scale
        out[j] = (r[j, k] + r[k, j]) * scale
        return
    if theta > SMALL_ANGLE:
        half = 0.5 * theta / math.sin(theta)
    else:
        half = 0.5 * (1.0 + theta * theta / 6.0)
    out[0] = half * (r[2, 1] - r[1, 2])
    out[1] = half * (r[0, 2] - r[2, 0])
    out[2] = half * (r[1, 0] - r[0, 1])


@njit(cache=True)
def pose_error(
    current: np.ndarray, target: np.ndarray, rotation_scale2: float, e: np.ndarray
) -> float:
    """Write ``[p_t - p, log3(R_t R^T)]`` into ``e``; return the combined error
    ``sqrt(|e_p|^2 + rotation_scale^2 |e_r|^2)``."""
    rel = np.empty((3, 3))
    for i in range(3):
        e[i] = target[i, 3] - current[i, 3]
        for j in range(3):
            rel[i, j] = (
                target[i, 0] * current[j, 0]
                + target[i, 1] * current[j, 1]
                + target[i, 2] * current[j, 2]
            )
    rot = np.empty(3)
    log3(rel, rot)
    e[3], e[4], e[5] = rot[0], rot[1], rot[2]
    lin2 = e[0] * e[0] + e[1] * e[1] + e[2] * e[2]
    ang2 = e[3] * e[3] + e[4] * e[4] + e[5] * e[5]
    return math.sqrt(lin2 + rotation_scale2 * ang2)


@njit(cache=True)
def pid_twist(
    e: np.ndarray,
    norm: float,
    gains: np.ndarray,
    velocity: np.ndarray,
    integral: np.ndarray,
    integrating: bool,
    limits: np.ndarray,
    dt: float,
    twist: np.ndarray,
) -> tuple[bool, bool]:
    """Write the saturated twist into ``twist`` and advance the integral.

    ``gains`` rows are kp, ki, kd and the integral limit; ``velocity`` is the TCP's
    filtered velocity (zeros without a D term); ``limits`` holds the linear and
    angular speed limits and the integral zone. Returns (saturated, integrating).
    """
    for i in range(6):
        twist[i] = gains[0, i] * e[i] - gains[2, i] * velocity[i]
        if integrating:
            twist[i] += integral[i]
    lin = math.sqrt(twist[0] * twist[0] + twist[1] * twist[1] + twist[2] * twist[2])
    ang = math.sqrt(twist[3] * twist[3] + twist[4] * twist[4] + twist[5] * twist[5])
    factor = 1.0
    if lin > limits[0]:
        factor = limits[0] / lin
    if ang * factor > limits[1]:
        factor = limits[1] / ang
    saturated = factor < 1.0
    if saturated:
        for i in range(6):
            twist[i] *= factor
    # anti-windup: integrate only near the target and while not saturated
    if not saturated and norm < limits[2] and (gains[1, 0] != 0.0 or gains[1, 3] != 0.0):
        for i in range(6):
            v = integral[i] + gains[1, i] * e[i] * dt
            bound = gains[3, i]
            integral[i] = min(max(v, -bound), bound)
        integrating = True
    return saturated, integrating
