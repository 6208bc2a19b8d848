"""The simulated arm: the shared arm controller, its joint velocities integrated exactly."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from pbd.cell.arm_control import ArmController
from pbd.cell.interfaces import ArmState, Goal, Progress
from pbd.control.robot import RobotModel
from pbd.control.safety import SafetyLimits
from pbd.geometry import Matrix


class SimArm:
    """An arm whose joints follow the commanded velocities exactly (within the joint limits)."""

    def __init__(
        self,
        model: RobotModel,
        world_T_base: Matrix,
        q0: np.ndarray,
        safety: SafetyLimits,
        clock: Callable[[], float],
    ) -> None:
        self.model = model
        self.world_T_base = world_T_base
        self.true_world_T_base = world_T_base
        """Where the base really stands (differs under a certification's calibration error)."""
        self.q = np.array(q0, dtype=float)
        self.qdot = np.zeros(model.nq)
        self._now = clock
        self.controller = ArmController(model, world_T_base, safety, lambda: (self.q, self.qdot))

    @property
    def goal(self) -> Goal | None:
        return self.controller.goal

    def state(self) -> ArmState:
        return ArmState(self._now(), self.q.copy(), self.qdot.copy())

    def tcp_pose(self) -> Matrix:
        return self.world_T_base @ self.model.fk(self.q)

    def frame_pose(self, frame: str) -> Matrix:
        return self.world_T_base @ self.model.frame_pose(self.q, frame)

    def set_goal(self, goal: Goal | None) -> None:
        self.controller.set_goal(goal)

    def track(self, target: Matrix, speed: float = 1.0) -> None:
        self.controller.track(target, speed)

    def hold(self) -> None:
        self.controller.hold()

    def progress(self) -> Progress:
        return self.controller.progress()

    def at_rest(self) -> bool:
        return not np.any(self.qdot)

    def true_tcp_pose(self) -> Matrix:
        """world_T_tcp as it really is (what the world and the fingers meet)."""
        return self.true_world_T_base @ self.model.fk(self.q)

    def true_frame_pose(self, frame: str) -> Matrix:
        return self.true_world_T_base @ self.model.frame_pose(self.q, frame)

    def step(self, dt: float, true_dt: float | None = None) -> None:
        """One control period: command for ``dt``, then integrate over ``true_dt`` (the
        period's real length under control jitter; ``dt`` without it)."""
        self.qdot = np.asarray(self.controller.step(self.q, self.qdot, dt), dtype=float)
        moved = dt if true_dt is None else true_dt
        q = self.q + self.qdot * moved  # a new array: states handed out keep their values
        np.minimum(q, self.model.q_max, out=q)
        self.q = np.maximum(q, self.model.q_min, out=q)
