"""The control law of every velocity-driven arm: goals in, safe joint velocities out.

A backend measures the joints, calls :meth:`ArmController.step` once per
control period and sends the joint velocities it returns (the sim integrates
them; a real arm's velocity interface executes them). One implementation
serves every backend, so the paper's task-space PID, the QP IK with its
nullspace posture and the safety filter are the same on the simulated and
on the real arm:

- pose goals: task-space PID -> safety filter (TCP speed, workspace box,
  acceleration; world frame) -> QP differential IK;
- joint goals: the joint-space mover, scaled as a whole so the TCP keeps within
  the same speed and box limits;
- trajectories (a checked transfer): the trajectory's velocity as feed-forward and
  :data:`TRACKING_GAIN` on the error to its position, scaled by the same filter;
- hold: decelerate within the joint acceleration limits (a stop never jerks).

A pose goal whose target lies outside the workspace box is refused before the
arm moves (:class:`GoalRejected`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from pbd import geometry
from pbd.cell.interfaces import (
    Goal,
    GoalRejected,
    JointGoal,
    PoseGoal,
    Progress,
    TrajectoryGoal,
)
from pbd.control.controller import JointController, PoseController
from pbd.control.robot import RobotModel
from pbd.control.safety import SafetyFilter, SafetyLimits
from pbd.control.warmup import warm_up
from pbd.geometry import Matrix, rotation_angle

SETTLED_SPEED = 0.02
"""Largest joint speed (rad/s) at which the arm counts as arrived."""
SETTLED_TCP_SPEED = 0.002
"""Largest TCP speed (m/s) at which a pose goal counts as arrived: the nullspace posture
motion can keep the joints near ``SETTLED_SPEED`` while the TCP still drifts."""
SETTLED_TCP_ROTATION = 0.01
"""Largest TCP angular speed (rad/s) at which a pose goal counts as arrived."""

TRACKING_GAIN = 20.0
"""Feedback on a trajectory's position error, 1/s: the feed-forward carries the motion,
this takes up what the arm lags (a servo's delay, a filter's scaling)."""

SETTLE_HANDOVER_S = 0.1
"""How long past a trajectory's end the joint feedback has before the pose PID takes the
rest of the way, s."""

StateFn = Callable[[], tuple[np.ndarray, np.ndarray]]
"""Returns the measured (q, dq) now."""


def _xyz(p) -> str:
    return "(" + ", ".join(f"{float(v):.3f}" for v in p) + ")"


class ArmController:
    """Follows one goal at a time from the measured joint state, within the safety limits."""

    def __init__(
        self,
        model: RobotModel,
        world_T_base: Matrix,
        safety: SafetyLimits,
        state: StateFn,
        clock: Callable[[], float] | None = None,
    ) -> None:
        """``clock``: the cell's time, for a controller that judges progress but is never
        stepped (a twin of one in another process): a trajectory's clock is then the time
        since its goal was set, not the periods stepped."""
        warm_up()  # the compiled kernels load now, not in the first control periods
        self.model = model
        self.world_T_base = world_T_base
        self.base_T_world = geometry.invert(world_T_base)
        self._world_R_base = world_T_base[:3, :3].copy()
        self._base_is_world_aligned = bool(np.allclose(self._world_R_base, np.eye(3)))
        self._base_origin = world_T_base[:3, 3].copy()
        self.safety = safety
        self.filter = SafetyFilter(safety)
        self._state = state
        self.pose_controller = PoseController(model)
        self.pose_controller.twist_filter = self._safe_twist
        self.joint_controller = JointController(model)
        self._max_linear = self.pose_controller.pid.max_linear_speed
        self._max_angular = self.pose_controller.pid.max_angular_speed
        self.goal: Goal | None = None
        self._elapsed = 0.0
        """Time since the goal was set, s (a trajectory's clock)."""
        self._clock = clock
        self._set_at = clock() if clock is not None else 0.0
        self._tracking = False
        self._trajectory_end: tuple[Goal | None, Matrix] = (None, np.eye(4))
        """A trajectory's end TCP pose (base frame), computed once per goal."""
        self._target_in_base: tuple[Goal | None, Matrix] = (None, np.eye(4))
        """The pose goal's target in the base frame, computed once per goal."""

    # -- goals ----------------------------------------------------------------
    @property
    def elapsed(self) -> float:
        """Seconds on the goal's clock."""
        if self._clock is not None:
            return self._clock() - self._set_at
        return self._elapsed

    def set_goal(self, goal: Goal | None) -> None:
        """Start a new goal from the current state (no jump); None holds. A trajectory that
        follows the one being tracked takes over from it on the same clock."""
        self._tracking = False
        if goal is self.goal:
            return
        if isinstance(goal, TrajectoryGoal) and goal.follows is not None:
            goal = self._taking_over(goal)
            if goal is None:
                return
        if isinstance(goal, PoseGoal) and not self.safety.contains(goal.target[:3, 3]):
            raise GoalRejected(
                f"TCP target {_xyz(goal.target[:3, 3])} m is outside the cell's workspace box "
                f"{_xyz(self.safety.workspace_min)}..{_xyz(self.safety.workspace_max)} m"
            )
        q, dq = self._state()
        self.goal = goal
        self._elapsed = 0.0
        self._set_at = self._clock() if self._clock is not None else 0.0
        if isinstance(goal, PoseGoal):
            self.pose_controller.reset(q)
            self.filter.reset(self._tcp_twist(q, dq))
            pid = self.pose_controller.pid
            pid.max_linear_speed = self._max_linear * goal.speed
            pid.max_angular_speed = self._max_angular * goal.speed
        elif isinstance(goal, JointGoal):
            self.joint_controller.reset(dq)
            self.joint_controller.v_max = self.model.v_max * min(goal.speed, 1.0)

    def _taking_over(self, goal: TrajectoryGoal) -> TrajectoryGoal | None:
        """A following goal installed on the followed one's clock (None: done), or what to
        start afresh: in time, the arm goes on without stopping; too late to leave the
        followed motion where the new one does, it ends that motion and then runs the
        fallback from rest; the followed goal no longer tracked (it ended, a hold), the
        fallback alone from where the arm is. All three end where the goal ends."""
        assert goal.follows is not None and goal.fallback is not None
        token, leaves = goal.follows
        current, elapsed = self.goal, self.elapsed
        if isinstance(current, TrajectoryGoal) and current.token == token:
            if elapsed <= leaves:
                self.goal = goal
                return None
            if elapsed < current.trajectory.duration:
                self.goal = replace(goal, trajectory=current.trajectory.then(goal.fallback))
                return None
        return replace(goal, trajectory=goal.fallback, follows=None, fallback=None)

    def track(self, target: Matrix, speed: float = 1.0) -> None:
        """Follow a streamed TCP target: the PID keeps its state between updates."""
        if isinstance(self.goal, PoseGoal) and self._tracking:
            if not self.safety.contains(target[:3, 3]):
                return  # the last in-box target stays the goal; the filter holds the wall
            g = self.goal
            self.goal = PoseGoal(target, g.position_tolerance, g.orientation_tolerance, speed)
            return
        self.set_goal(PoseGoal(target, speed=speed))
        self._tracking = True

    def hold(self) -> None:
        self.set_goal(None)

    # -- state ----------------------------------------------------------------
    def tcp_pose(self, q: np.ndarray) -> Matrix:
        return self.world_T_base @ self.model.fk(q)

    def progress(self) -> Progress:
        q, dq = self._state()
        goal = self.goal
        settled = float(np.max(np.abs(dq))) <= SETTLED_SPEED
        if isinstance(goal, PoseGoal):
            pose = self.tcp_pose(q)
            pos = math.dist(goal.target[:3, 3].tolist(), pose[:3, 3].tolist())
            rot = rotation_angle(pose[:3, :3], goal.target[:3, :3])
            ok = pos <= goal.position_tolerance and rot <= goal.orientation_tolerance
            if ok and settled:
                vx, vy, vz, wx, wy, wz = self._tcp_twist(q, dq).tolist()
                settled = (
                    math.hypot(vx, vy, vz) <= SETTLED_TCP_SPEED
                    and math.hypot(wx, wy, wz) <= SETTLED_TCP_ROTATION
                )
            return Progress(ok and settled, pos, rot)
        if isinstance(goal, JointGoal):
            err = float(np.max(np.abs(goal.q - q)))
            return Progress(err <= goal.tolerance and settled, 0.0, 0.0, err)
        if isinstance(goal, TrajectoryGoal):  # at its end and still (it stops nowhere else)
            if self._trajectory_end[0] is not goal:
                self._trajectory_end = (goal, self.model.fk(goal.trajectory.end))
            end, pose = self._trajectory_end[1], self.model.fk(q)
            pos = math.dist(end[:3, 3].tolist(), pose[:3, 3].tolist())
            rot = rotation_angle(pose[:3, :3], end[:3, :3])
            ok = pos <= goal.position_tolerance and rot <= goal.orientation_tolerance
            err = float(np.max(np.abs(goal.trajectory.end - q)))
            return Progress(ok and settled, pos, rot, err, self.elapsed)
        return Progress(settled, 0.0, 0.0)

    # -- one control period -----------------------------------------------------
    def step(self, q: np.ndarray, dq: np.ndarray, dt: float) -> np.ndarray:
        """The joint velocities to command for the next ``dt`` seconds."""
        goal = self.goal
        if isinstance(goal, PoseGoal):
            if self._target_in_base[0] is not goal:
                self._target_in_base = (goal, self.base_T_world @ goal.target)
            return self.pose_controller.step(q, self._target_in_base[1], dt)
        if isinstance(goal, JointGoal):
            qdot = self.joint_controller.step(q, goal.q, dt)
            qdot, scale = self._within_filter(q, qdot, dt, min(goal.speed, 1.0))
            if scale < 1.0:
                self.joint_controller.reset(qdot)
            return qdot
        if isinstance(goal, TrajectoryGoal):
            self._elapsed += dt
            if self._elapsed > goal.trajectory.duration + SETTLE_HANDOVER_S:
                return self._settle_at_end(goal, q, dt)
            q_ref, dq_ref = goal.trajectory.sample(self._elapsed)
            qdot = np.clip(
                dq_ref + TRACKING_GAIN * (q_ref - q), -self.model.v_max, self.model.v_max
            )
            return self._within_filter(q, qdot, dt, 1.0)[0]
        dv = self.model.a_max * dt
        return dq - np.clip(dq, -dv, dv)

    def _settle_at_end(self, goal: TrajectoryGoal, q: np.ndarray, dt: float) -> np.ndarray:
        """The last fraction of a millimetre to the trajectory's end, by the pose PID (as a
        pose goal converges): a real arm's servo and command filter leave joint errors of
        ~1e-4 rad the joint feedback does not take up, more than a tight Move tolerance
        (0.0005 rad) allows (measured on franky-sim: the survey move timed out at 0.0 mm)."""
        if self._target_in_base[0] is not goal:
            self._target_in_base = (goal, self.model.fk(goal.trajectory.end))
            self.pose_controller.reset(q)
        return self.pose_controller.step(q, self._target_in_base[1], dt)

    def _within_filter(
        self, q: np.ndarray, qdot: np.ndarray, dt: float, speed: float
    ) -> tuple[np.ndarray, float]:
        """``qdot`` scaled as a whole so the TCP keeps the speed and box limits (and the scale)."""
        pose, jac = self.model.kinematics(q)
        twist = self._to_world(jac @ qdot)
        position = (self.world_T_base @ pose)[:3, 3]
        scale = self.filter.scale(twist, position, dt, speed)
        return (qdot * scale if scale < 1.0 else qdot), scale

    # -- frames -------------------------------------------------------------------
    def _to_world(self, twist: np.ndarray) -> np.ndarray:
        if self._base_is_world_aligned:
            return twist
        r = self._world_R_base
        return np.concatenate([r @ twist[:3], r @ twist[3:]])

    def _tcp_twist(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        _, jac = self.model.kinematics(q)
        return self._to_world(jac @ dq)

    def _safe_twist(self, twist: np.ndarray, base_T_tcp: Matrix, dt: float) -> np.ndarray:
        """The PID's twist (base frame) through the safety filter (world frame)."""
        if self._base_is_world_aligned:
            return self.filter(twist, base_T_tcp[:3, 3] + self._base_origin, dt)
        position = self._world_R_base @ base_T_tcp[:3, 3] + self._base_origin
        safe = self.filter(self._to_world(twist), position, dt)
        r = self._world_R_base.T
        return np.concatenate([r @ safe[:3], r @ safe[3:]])
