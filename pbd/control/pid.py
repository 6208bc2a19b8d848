"""Task-space PID with two gain sets (the paper's Eq. 1), made safe to switch.

Error ``e = [p_t - p, log(R_t R^T)]`` lives in the base frame (orientation on
SO(3) through the log map, so it is exact for large rotations). The paper
switches between a slow set (far targets: gentle approach) and a fast set
(close targets: crisp settling) on a threshold of ``|e|``. Added here so the
switch is usable on a robot:

- hysteresis: slow -> fast below ``switch_threshold``, fast -> slow only above
  ``switch_threshold + hysteresis`` (no chattering at the boundary);
- gain blending over ``blend_time`` after a switch, and an integral stored as
  the accumulated ``Ki e dt`` (so changing ``Ki`` never steps the output);
- integral anti-windup: clamped to ``i_limit`` and frozen while saturated;
- derivative on the measurement (the TCP's own velocity, low-pass filtered),
  so a target jump gives no derivative kick;
- twist saturation: linear and angular norms limited by one common factor,
  so the 6-D direction (the screw the TCP follows) is kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pbd.control.kernel_arrays import c_float64
from pbd.control.pid_kernel import pid_twist
from pbd.control.pid_kernel import pose_error as compiled_pose_error
from pbd.geometry import Matrix

Vector = NDArray[np.float64]


@dataclass(frozen=True)
class PIDGains:
    """One gain set; linear gains act on metres, angular ones on radians.

    ``i_limit`` bounds the integral's contribution (m/s for the linear part,
    rad/s for the angular part).
    """

    kp_linear: float
    kp_angular: float
    ki_linear: float = 0.0
    ki_angular: float = 0.0
    kd_linear: float = 0.0
    kd_angular: float = 0.0
    i_limit_linear: float = 0.005
    i_limit_angular: float = 0.02

    def vectors(self) -> tuple[Vector, Vector, Vector, Vector]:
        """(kp, ki, kd, i_limit) as 6-vectors ``[lin x3, ang x3]``."""

        def six(lin: float, ang: float) -> Vector:
            return np.array([lin, lin, lin, ang, ang, ang], dtype=float)

        return (
            six(self.kp_linear, self.kp_angular),
            six(self.ki_linear, self.ki_angular),
            six(self.kd_linear, self.kd_angular),
            six(self.i_limit_linear, self.i_limit_angular),
        )


SLOW_GAINS = PIDGains(kp_linear=1.5, kp_angular=1.5)
"""Far from the target: a gentle, predictable approach (time constant 0.67 s)."""
FAST_GAINS = PIDGains(
    kp_linear=8.0,
    kp_angular=8.0,
    ki_linear=16.0,
    ki_angular=16.0,
    i_limit_linear=0.005,
    i_limit_angular=0.02,
)
"""Close to the target: crisp settling; PI critically damped (ki = kp^2 / 4)."""


def pose_error(current: Matrix, target: Matrix) -> Vector:
    """6-vector ``[p_t - p, log3(R_t R^T)]`` in the base frame."""
    e = np.empty(6)
    compiled_pose_error(c_float64(current), c_float64(target), 0.0, e)
    return e


class TaskSpacePID:
    """Pose error -> TCP twist ``[vx, vy, vz, wx, wy, wz]`` (base frame).

    ``switch_threshold`` and ``hysteresis`` are in metres of the combined
    error ``sqrt(|e_p|^2 + (rotation_scale |e_r|)^2)``; ``rotation_scale``
    (m/rad) says how many metres one radian of orientation error counts as.
    ``derivative_filter`` is the time constant (s) of the measured-velocity
    low-pass used by the D term; the integral only accumulates while the
    combined error is below ``integral_zone`` (m) and the twist is not
    saturated (anti-windup).
    """

    def __init__(
        self,
        slow: PIDGains = SLOW_GAINS,
        fast: PIDGains = FAST_GAINS,
        switch_threshold: float = 0.03,
        hysteresis: float = 0.01,
        max_linear_speed: float = 0.25,
        max_angular_speed: float = 1.0,
        *,
        rotation_scale: float = 0.1,
        blend_time: float = 0.1,
        derivative_filter: float = 0.005,
        integral_zone: float = 0.005,
    ) -> None:
        if switch_threshold <= 0 or hysteresis < 0:
            raise ValueError("switch_threshold must be > 0 and hysteresis >= 0")
        if max_linear_speed <= 0 or max_angular_speed <= 0:
            raise ValueError("speed limits must be positive")
        self.slow, self.fast = slow, fast
        self.switch_threshold = float(switch_threshold)
        self.hysteresis = float(hysteresis)
        self.max_linear_speed = float(max_linear_speed)
        self.max_angular_speed = float(max_angular_speed)
        self.rotation_scale = float(rotation_scale)
        self.blend_time = float(blend_time)
        self.derivative_filter = float(derivative_filter)
        self.integral_zone = float(integral_zone)
        self._sets = {"slow": slow.vectors(), "fast": fast.vectors()}
        self._use_derivative = bool(np.any(self._sets["slow"][2]) or np.any(self._sets["fast"][2]))
        self.mode = "slow"
        self.switches = 0
        self._table = np.array(self._sets["slow"])
        """The effective gains as rows (kp, ki, kd, i_limit): what the kernel reads."""
        self._gains = list(self._table)  # row views: blending writes the table
        self._limit_values = np.zeros(3)
        self._blend_from = [g.copy() for g in self._gains]
        self._blend_left = 0.0
        self._integral = np.zeros(6)
        self._integrating = False
        self._rs2 = self.rotation_scale**2
        self.error_norm = 0.0
        """Combined error (m) of the last update: the quantity the switch looks at."""
        self._velocity = np.zeros(6)
        self._last: Matrix | None = None
        self.error = np.zeros(6)
        self.saturated = False

    def reset(self, pose: Matrix | None = None) -> None:
        """Forget integral, derivative history and mode; ``pose`` is the current TCP pose."""
        self._integral[:] = 0.0
        self._integrating = False
        self._velocity[:] = 0.0
        self._last = None if pose is None else np.array(pose, dtype=float)
        self.mode = "slow"
        for cur, goal in zip(self._gains, self._sets["slow"], strict=True):
            cur[:] = goal
        self._blend_left = 0.0
        self.saturated = False

    def _switch(self, mode: str) -> None:
        """Change mode; the effective gains ramp from where they are now."""
        self.mode = mode
        self.switches += 1
        if self.blend_time <= 0.0:
            for cur, goal in zip(self._gains, self._sets[mode], strict=True):
                cur[:] = goal
            return
        for start, cur in zip(self._blend_from, self._gains, strict=True):
            start[:] = cur
        self._blend_left = self.blend_time

    def _update_gains(self, dt: float) -> None:
        """Effective (kp, ki, kd, i_limit), blended linearly after a switch."""
        target = self._sets[self.mode]
        self._blend_left = max(self._blend_left - dt, 0.0)
        w = 1.0 - self._blend_left / self.blend_time
        for cur, start, goal in zip(self._gains, self._blend_from, target, strict=True):
            np.multiply(start, 1.0 - w, out=cur)
            cur += w * goal

    def update(self, current: Matrix, target: Matrix, dt: float) -> Vector:
        """The twist to command now (saturated), from the current and target TCP poses."""
        if dt <= 0:
            raise ValueError("dt must be positive")
        e = self.error
        norm = compiled_pose_error(c_float64(current), c_float64(target), self._rs2, e)
        self.error_norm = norm
        if self.mode == "slow" and norm < self.switch_threshold:
            self._switch("fast")
        elif self.mode == "fast" and norm > self.switch_threshold + self.hysteresis:
            self._switch("slow")
        if self._blend_left > 0.0:
            self._update_gains(dt)
        if self._use_derivative:
            # Derivative on the measurement: the TCP's own (filtered) velocity,
            # so a jump of the target gives no derivative kick.
            last = self._last
            if last is not None:
                meas = np.empty(6)  # [p - p_last, log3(R R_last^T)]
                compiled_pose_error(last, c_float64(current), 0.0, meas)
                meas /= dt
                alpha = dt / (self.derivative_filter + dt)
                self._velocity += alpha * (meas - self._velocity)
                last[:] = current
            else:
                self._last = np.array(current, dtype=float)
        twist = np.empty(6)
        self.saturated, self._integrating = pid_twist(
            e, norm, self._table, self._velocity, self._integral, self._integrating,
            self._limits(), dt, twist,
        )  # fmt: skip
        return twist

    def _limits(self) -> Vector:
        """The kernel's limits, read each step: users change the speeds per goal."""
        limits = self._limit_values
        limits[0] = self.max_linear_speed
        limits[1] = self.max_angular_speed
        limits[2] = self.integral_zone
        return limits
