"""The ROS 2 arm as the cell's :class:`~pbd.cell.interfaces.Arm`, and robot time as its clock.

The control law runs on DDS's receive thread, once per joint state
(:mod:`.link`); goals arrive from the engine's thread, so every use of the
controller holds one lock.
"""

from __future__ import annotations

import threading

import numpy as np

from pbd.cell.arm_control import ArmController
from pbd.cell.interfaces import ArmState, Goal, Progress
from pbd.cell.ros2.link import JointSample, RobotLink
from pbd.control.robot import RobotModel
from pbd.control.safety import SafetyLimits
from pbd.geometry import Matrix

REST_SPEED = 1e-3
"""Measured joint speed (rad/s) below which a joint counts as stopped."""


class Ros2Arm:
    """An arm whose joint velocities a ros2_control forward velocity controller executes.

    ``model`` serves the caller's thread; ``control_model`` (the same robot, its own
    Pinocchio data) the control law's, always under the lock.
    """

    def __init__(
        self,
        model: RobotModel,
        control_model: RobotModel,
        world_T_base: Matrix,
        safety: SafetyLimits,
        link: RobotLink,
        period_s: float,
    ) -> None:
        self.model = model
        self.world_T_base = world_T_base
        self.period_s = period_s
        self.link = link
        self._lock = threading.Lock()
        self._command = np.zeros(model.nq)
        self.controller = ArmController(control_model, world_T_base, safety, self._measured)

    @property
    def _sample(self) -> JointSample:
        """The latest joint state (the link has one before an arm is made)."""
        sample = self.link.latest
        assert sample is not None
        return sample

    def _measured(self) -> tuple[np.ndarray, np.ndarray]:
        s = self._sample
        return s.q, s.dq

    def step(self, sample: JointSample) -> np.ndarray:
        """The velocity command answering one joint state (the link's thread)."""
        with self._lock:
            qdot = self.controller.step(sample.q, sample.dq, self.period_s)
            self._command = np.asarray(qdot, dtype=float)
        return self._command

    @property
    def goal(self) -> Goal | None:
        return self.controller.goal

    def state(self) -> ArmState:
        s = self._sample
        return ArmState(s.stamp, s.q.copy(), s.dq.copy())

    def tcp_pose(self) -> Matrix:
        return self.world_T_base @ self.model.fk(self._sample.q)

    def frame_pose(self, frame: str) -> Matrix:
        return self.world_T_base @ self.model.frame_pose(self._sample.q, frame)

    def _checked(self) -> None:
        self.link.check()

    def set_goal(self, goal: Goal | None) -> None:
        self._checked()
        with self._lock:
            self.controller.set_goal(goal)

    def track(self, target: Matrix, speed: float = 1.0) -> None:
        self._checked()
        with self._lock:
            self.controller.track(target, speed)

    def hold(self) -> None:
        """Decelerate and hold (after a fault the link already commanded zero)."""
        with self._lock:
            self.controller.hold()

    def progress(self) -> Progress:
        self._checked()
        with self._lock:
            return self.controller.progress()

    def at_rest(self) -> bool:
        with self._lock:
            commanded = float(np.max(np.abs(self._command)))
        return commanded <= REST_SPEED and float(np.max(np.abs(self._sample.dq))) <= REST_SPEED


class Ros2Clock:
    """Robot time: ``now`` is the latest joint state's stamp; ``wait`` blocks while it
    advances, and raises the link's fault (no state for the timeout) instead of hanging."""

    def __init__(self, link: RobotLink) -> None:
        self.link = link

    def now(self) -> float:
        return self.link.now()

    def wait(self, dt: float) -> None:
        self.link.wait_until(self.link.now() + dt)
