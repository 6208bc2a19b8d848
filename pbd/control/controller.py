"""One control step: pose target -> joint velocities, and a joint-space mover.

:class:`PoseController` chains one kinematics pass, the task-space PID and
the QP differential IK; it is what the engine calls at 1 kHz.
:class:`JointController` moves joints to a configuration at bounded speed and
acceleration (e.g. to the ready pose) without task-space tracking.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from pbd.control.ik import DifferentialIK, IKSolution, braking_bounds
from pbd.control.pid import TaskSpacePID
from pbd.control.robot import RobotModel
from pbd.geometry import Matrix, rotation_angle

Vector = NDArray[np.float64]


class PoseController:
    """Task-space PID + QP IK with the nullspace posture objective."""

    def __init__(
        self,
        model: RobotModel,
        pid: TaskSpacePID | None = None,
        ik: DifferentialIK | None = None,
    ) -> None:
        self.model = model
        self.pid = pid if pid is not None else TaskSpacePID()
        self.ik = ik if ik is not None else DifferentialIK(model)
        self.last: IKSolution | None = None
        """Diagnostics of the last step (scale, sigma_min, damping, status)."""
        self.last_twist = np.zeros(6)
        self.twist_filter: Callable[[Vector, Matrix, float], Vector] | None = None
        """Applied to the PID's twist before the IK (the cell's safety filter), if set."""

    def reset(self, q: Vector) -> None:
        """Start from configuration ``q`` (no derivative or integral carry-over)."""
        self.pid.reset(self.model.fk(q))

    def step(
        self, q: Vector, target_pose: Matrix, dt: float, q_posture: Vector | None = None
    ) -> Vector:
        """Joint velocities for this step (``q_posture`` defaults to the model's home)."""
        pose, jac = self.model.kinematics(q)
        twist = self.pid.update(pose, target_pose, dt)
        if self.twist_filter is not None:
            twist = self.twist_filter(twist, pose, dt)
        posture = self.model.home if q_posture is None else q_posture
        self.last = self.ik.solve(q, twist, posture, dt, jac)
        self.last_twist = twist
        return self.last.qdot

    def pose_error(self, q: Vector, target: Matrix) -> tuple[float, float]:
        """(position error in m, rotation error in rad) of the TCP at ``q``."""
        pose = self.model.fk(q)
        return (
            float(np.linalg.norm(target[:3, 3] - pose[:3, 3])),
            rotation_angle(pose[:3, :3], target[:3, :3]),
        )


class JointController:
    """Joint-space mover: speed-, acceleration- and position-limit-aware.

    Each joint follows the time-optimal braking profile
    ``|qdot| <= sqrt(2 a |e|)`` towards its target (so it arrives without
    overshoot), the command changes by at most ``a_max dt`` per step, and the
    braking bounds of the position limits are applied last. ``speed_scale``
    and ``accel_scale`` (0..1] slow the move down uniformly.
    """

    def __init__(
        self, model: RobotModel, *, speed_scale: float = 1.0, accel_scale: float = 1.0
    ) -> None:
        if not (0 < speed_scale <= 1 and 0 < accel_scale <= 1):
            raise ValueError("speed_scale and accel_scale must be in (0, 1]")
        self.model = model
        self.v_max = model.v_max * speed_scale
        self.a_max = model.a_max * accel_scale
        self._qdot = np.zeros(model.nq)

    def reset(self, qdot: Vector | None = None) -> None:
        """Current joint velocity the next command must start from (default: at rest)."""
        self._qdot = np.zeros(self.model.nq) if qdot is None else np.array(qdot, dtype=float)

    def step(self, q: Vector, q_target: Vector, dt: float) -> Vector:
        """The next joint velocity command towards ``q_target``."""
        if dt <= 0:
            raise ValueError("dt must be positive")
        e = np.clip(q_target, self.model.q_min, self.model.q_max) - q
        # Braking profile (0.9 a leaves margin for the discrete steps), and never
        # more than the remaining distance in one step.
        speed = np.minimum(
            np.minimum(self.v_max, np.sqrt(1.8 * self.a_max * np.abs(e))), np.abs(e) / dt
        )
        desired = np.sign(e) * speed
        dv = self.a_max * dt
        qdot = np.clip(desired, self._qdot - dv, self._qdot + dv)
        lo, hi = braking_bounds(q, self.model.q_min, self.model.q_max, self.v_max, self.a_max, dt)
        np.clip(qdot, lo, hi, out=qdot)
        self._qdot = qdot
        return qdot.copy()

    def done(self, q: Vector, q_target: Vector, tol: float = 1e-4) -> bool:
        """Whether ``q`` is within ``tol`` of the target on every joint and at rest."""
        return bool(
            np.all(np.abs(np.asarray(q_target) - q) <= tol) and np.all(np.abs(self._qdot) <= 1e-3)
        )
