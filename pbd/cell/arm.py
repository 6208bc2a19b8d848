"""The arm of a cell: motion goals in, joint velocities out, one control step at a time.

A primitive hands the arm a goal (a TCP pose in the world, or a joint
configuration) and watches ``progress()``; the arm runs the control layer
(task-space PID + QP IK, or the joint-space mover) at the control rate.
Holding decelerates within the acceleration limits: stop never means a jerk.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pbd import geometry
from pbd.control.controller import JointController, PoseController
from pbd.control.robot import RobotModel
from pbd.geometry import Matrix, rotation_angle


@dataclass(frozen=True)
class PoseGoal:
    """Bring the TCP to ``target`` (world frame)."""

    target: Matrix
    position_tolerance: float = 0.0005
    orientation_tolerance: float = 0.005
    speed: float = 1.0


@dataclass(frozen=True)
class JointGoal:
    """Bring the joints to ``q`` (rad)."""

    q: np.ndarray
    tolerance: float = 0.002
    speed: float = 1.0


@dataclass(frozen=True)
class Progress:
    """How far the arm is from its goal."""

    arrived: bool
    position_error: float
    orientation_error: float
    joint_error: float = 0.0


SETTLED_SPEED = 0.02
"""Largest joint speed (rad/s) at which the arm counts as arrived."""


class SimArm:
    """An arm whose joints integrate the commanded velocities exactly (simulated)."""

    def __init__(self, model: RobotModel, world_T_base: Matrix, q0: np.ndarray) -> None:
        self.model = model
        self.world_T_base = world_T_base
        self.base_T_world = geometry.invert(world_T_base)
        self.q = np.array(q0, dtype=float)
        self.qdot = np.zeros(model.nq)
        self.pose_controller = PoseController(model)
        self.joint_controller = JointController(model)
        self._max_linear = self.pose_controller.pid.max_linear_speed
        self._max_angular = self.pose_controller.pid.max_angular_speed
        self.goal: PoseGoal | JointGoal | None = None
        self._tracking = False

    # -- state ------------------------------------------------------------------
    def tcp_pose(self) -> Matrix:
        """world_T_tcp."""
        return self.world_T_base @ self.model.fk(self.q)

    def frame_pose(self, frame: str) -> Matrix:
        return self.world_T_base @ self.model.frame_pose(self.q, frame)

    # -- commands ---------------------------------------------------------------
    def track(self, target: Matrix, speed: float = 1.0) -> None:
        """Follow a streamed TCP target (teleoperation): the PID keeps its state
        between updates, so a moving target is tracked smoothly, not restarted."""
        if isinstance(self.goal, PoseGoal) and self._tracking:
            self.goal = PoseGoal(
                target, self.goal.position_tolerance, self.goal.orientation_tolerance, speed
            )
            return
        self.set_goal(PoseGoal(target, speed=speed))
        self._tracking = True

    def set_goal(self, goal: PoseGoal | JointGoal | None) -> None:
        """Start a new goal from the current state (no jump); None holds."""
        self._tracking = False
        if goal is self.goal:
            return
        self.goal = goal
        if isinstance(goal, PoseGoal):
            self.pose_controller.reset(self.q)
            pid = self.pose_controller.pid
            pid.max_linear_speed = self._max_linear * goal.speed
            pid.max_angular_speed = self._max_angular * goal.speed
        elif isinstance(goal, JointGoal):
            self.joint_controller.reset(self.qdot)

    def hold(self) -> None:
        self.set_goal(None)

    def progress(self) -> Progress:
        goal = self.goal
        settled = float(np.max(np.abs(self.qdot))) <= SETTLED_SPEED
        if isinstance(goal, PoseGoal):
            pose = self.tcp_pose()
            pos = float(np.linalg.norm(goal.target[:3, 3] - pose[:3, 3]))
            rot = rotation_angle(pose[:3, :3], goal.target[:3, :3])
            ok = pos <= goal.position_tolerance and rot <= goal.orientation_tolerance
            return Progress(ok and settled, pos, rot)
        if isinstance(goal, JointGoal):
            err = float(np.max(np.abs(goal.q - self.q)))
            return Progress(err <= goal.tolerance and settled, 0.0, 0.0, err)
        return Progress(settled, 0.0, 0.0)

    # -- simulation -------------------------------------------------------------
    def step(self, dt: float) -> None:
        goal = self.goal
        if isinstance(goal, PoseGoal):
            target = self.base_T_world @ goal.target
            qdot = self.pose_controller.step(self.q, target, dt)
        elif isinstance(goal, JointGoal):
            qdot = self.joint_controller.step(self.q, goal.q, dt)
        else:
            dv = self.model.a_max * dt
            qdot = self.qdot - np.clip(self.qdot, -dv, dv)
        self.qdot = np.asarray(qdot, dtype=float)
        self.q = np.clip(self.q + self.qdot * dt, self.model.q_min, self.model.q_max)
