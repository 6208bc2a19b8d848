"""Franka's published joint-interface limits, and the check of a recorded command stream.

libfranka refuses commanded signals beyond these (reflexes such as
``joint_motion_generator_acceleration_discontinuity``); simulators do not, so
the backend keeps within them by construction (:mod:`.command_filter`) and the
tests check every command it sent against this one table.
Source: Franka's "Robot and interface specifications" (FCI documentation).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pbd.control.robot import RobotModel

CYCLE_S = 1e-3
"""libfranka's control period: one command per millisecond of robot time."""


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits of a commanded joint signal (rad, rad/s, rad/s², rad/s³)."""

    q_min: tuple[float, ...]
    q_max: tuple[float, ...]
    dq_max: tuple[float, ...]
    ddq_max: tuple[float, ...]
    dddq_max: tuple[float, ...]

    def scaled(self, velocity: float, acceleration: float, jerk: float) -> JointLimits:
        """The same limits with a safety margin (fractions of the published values)."""
        return JointLimits(
            self.q_min,
            self.q_max,
            tuple(v * velocity for v in self.dq_max),
            tuple(a * acceleration for a in self.ddq_max),
            tuple(j * jerk for j in self.dddq_max),
        )


LIMITS: dict[str, JointLimits] = {
    "panda": JointLimits(
        q_min=(-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973),
        q_max=(2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973),
        dq_max=(2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100),
        ddq_max=(15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0),
        dddq_max=(7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0),
    ),
    "fr3": JointLimits(
        q_min=(-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159),
        q_max=(2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159),
        dq_max=(2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26),
        ddq_max=(10.0,) * 7,
        dddq_max=(5000.0,) * 7,
    ),
}
"""The published limits by robot generation (the cell file's ``franka.robot``)."""


def keep_within(model: RobotModel, limits: JointLimits) -> None:
    """Lower the model's joint velocity and acceleration limits to the command filter's.

    The shared controller plans with the model's limits (a hold decelerates at
    ``a_max``): above the filter's it would plan motions the filter then stretches,
    and the cell would declare limits its arm does not keep. Call before a
    controller is built on the model (the IK copies the limits).
    """
    np.minimum(model.v_max, limits.dq_max, out=model.v_max)
    np.minimum(model.a_max, limits.ddq_max, out=model.a_max)


@dataclass(frozen=True)
class Violation:
    """One commanded sample beyond a limit."""

    index: int
    time: float
    quantity: str
    joint: int
    value: float
    limit: float


def command_violations(
    times: np.ndarray, dq: np.ndarray, limits: JointLimits, *, start_at_rest: bool = True
) -> list[Violation]:
    """Every sample of a commanded joint-velocity stream beyond ``limits``.

    ``times`` are robot times (s) of the commands, ``dq`` their velocities
    (N x 7). Velocities are checked directly, accelerations and jerks as
    finite differences over the robot time between commands; the stream is
    taken to start and end at rest (zero velocity and acceleration), as every
    motion must.
    """
    times, dq = np.asarray(times, float), np.asarray(dq, float)
    if start_at_rest:
        dt0 = CYCLE_S
        times = np.concatenate([[times[0] - 2 * dt0, times[0] - dt0], times, [times[-1] + dt0]])
        zero = np.zeros((1, dq.shape[1]))
        dq = np.concatenate([zero, zero, dq, zero])
    out: list[Violation] = []
    dt = np.diff(times)
    acc = np.diff(dq, axis=0) / dt[:, None]
    jerk = np.diff(acc, axis=0) / dt[1:, None]
    for name, values, limit, offset in (
        ("velocity", dq, limits.dq_max, 0),
        ("acceleration", acc, limits.ddq_max, 1),
        ("jerk", jerk, limits.dddq_max, 2),
    ):
        bound = np.asarray(limit) * (1 + 1e-9)
        for i, j in zip(*np.nonzero(np.abs(values) > bound), strict=True):
            k = int(i) + offset
            out.append(
                Violation(k, float(times[k]), name, int(j), float(values[i, j]), float(limit[j]))
            )
    return out
