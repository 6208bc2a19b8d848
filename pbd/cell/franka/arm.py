"""The Franka arm as the cell's :class:`~pbd.cell.interfaces.Arm`, and the cell's clock.

The control law runs beside the robot link, in a process of its own
(:mod:`pbd.cell.franka.law`); this side keeps a twin of the same
:class:`~pbd.cell.arm_control.ArmController` fed with the published state, so
goals are refused (``GoalRejected``) before they leave this process and
``progress`` is judged here by the same rule the sim uses.
"""

from __future__ import annotations

import time

import numpy as np

from pbd.cell.arm_control import ArmController
from pbd.cell.franka import layout
from pbd.cell.franka.errors import FrankaFault
from pbd.cell.franka.robot_link import RobotLink
from pbd.cell.interfaces import ArmState, Goal, Progress
from pbd.control.robot import RobotModel
from pbd.control.safety import SafetyLimits
from pbd.geometry import Matrix

REST_SPEED = 0.01
"""Measured joint speed (rad/s) below which a Franka counts as stopped (sensor noise)."""
REST_COMMAND = 1e-3
"""Commanded joint speed (rad/s) below which the arm is told to stand still."""
STALL_S = 5.0
"""Wall time without robot time advancing before the link counts as stalled."""


class FrankaArm:
    """Goals to the link process; state from its shared block."""

    def __init__(
        self, link_: RobotLink, model: RobotModel, world_T_base: Matrix, safety: SafetyLimits
    ) -> None:
        self.link = link_
        self.model = model
        self.world_T_base = world_T_base
        self.controller = ArmController(
            model, world_T_base, safety, link_.joint_state, clock=lambda: self.state().time
        )

    @property
    def goal(self) -> Goal | None:
        return self.controller.goal

    def state(self) -> ArmState:
        s = self.link.snapshot()
        return ArmState(float(s[layout.TIME]), s[layout.Q], layout.joint_velocity(s))

    def tcp_pose(self) -> Matrix:
        q, _ = self.link.joint_state()
        return self.world_T_base @ self.model.fk(q)

    def frame_pose(self, frame: str) -> Matrix:
        q, _ = self.link.joint_state()
        return self.world_T_base @ self.model.frame_pose(q, frame)

    def measured_tcp_pose(self) -> Matrix:
        """world_T_EE as the robot reports it (``O_T_EE``), for checks against our model."""
        o_t_ee = self.link.snapshot()[layout.O_T_EE].reshape(4, 4, order="F")
        return self.world_T_base @ o_t_ee

    def external_wrench(self) -> np.ndarray:
        """The robot's estimate of the external wrench on the EE (base frame, N and N·m)."""
        return self.link.snapshot()[layout.WRENCH]

    def set_goal(self, goal: Goal | None) -> None:
        self.link.check()
        self.controller.set_goal(goal)
        self.link.send("goal", goal)

    def track(self, target: Matrix, speed: float = 1.0) -> None:
        self.link.check()
        self.controller.track(target, speed)
        self.link.send("track", target, speed)

    def hold(self) -> None:
        """Decelerate and hold; after a fault the robot already stopped, so only the twin."""
        self.controller.hold()
        if self.link.fault is None:
            self.link.send("hold")

    def progress(self) -> Progress:
        self.link.check()
        return self.controller.progress()

    def at_rest(self) -> bool:
        s = self.link.snapshot()
        commanded = float(np.max(np.abs(s[layout.CMD])))
        measured = float(np.max(np.abs(layout.joint_velocity(s))))
        return commanded <= REST_COMMAND and measured <= REST_SPEED

    def record_commands(self, on: bool = True) -> None:
        """Start (afresh) or stop recording every joint-velocity command sent to the robot."""
        self.link.send("record", on)

    def recorded_commands(self) -> tuple[np.ndarray, np.ndarray]:
        """The recorded commands: robot times (s) and joint velocities (N x 7, rad/s)."""
        times, dq = self.link.request(("commands",), "commands", in_fault=True)
        return times, dq

    def recorded_timing(self) -> np.ndarray:
        """Per recorded cycle (s): wall time at the state's arrival, robot gap, the time to
        answer the robot, and the cycle's whole work (the answer and the next command)."""
        (timing,) = self.link.request(("timing",), "timing", in_fault=True)
        return timing

    def recover(self) -> None:
        """libfranka's automatic error recovery; the arm then holds where it is."""
        self.link.recover()
        self.controller.hold()


class FrankaClock:
    """Robot time: ``now`` is the robot's clock; ``wait`` sleeps while it advances.

    Robot time never runs ahead of wall time (a Franka's clock is real time, a
    simulator's is slower), so ``wait`` sleeps the robot time still to go in one
    piece and looks again: a few wake-ups per wait, not a poll every few ms (a
    5 ms poll in the engine's process raised the link's missed deadlines eightfold
    on two shared cores). A fault the link reports wakes it at once."""

    MIN_SLEEP_S = 0.001
    """Shortest sleep: robot time moves in 1 ms cycles."""
    MAX_SLEEP_S = 0.5
    """Longest sleep between two looks (a stalled robot is noticed within this)."""

    def __init__(self, link_: RobotLink) -> None:
        self.link = link_

    def now(self) -> float:
        return self.link.time()

    def wait(self, dt: float) -> None:
        """Let ``dt`` s of robot time pass; raises :class:`FrankaFault` if the link fails."""
        start = last = self.link.time()
        until = start + dt
        seen = time.monotonic()
        while True:
            self.link.check()
            now = self.link.time()
            if now >= until - 1e-9:
                return
            if now > last:
                last, seen = now, time.monotonic()
            elif time.monotonic() - seen > STALL_S:
                raise FrankaFault(
                    f"the Franka at {self.link.config.host} sent no state for {STALL_S:.0f} s"
                )
            self.link.sleep(min(max(until - now, self.MIN_SLEEP_S), self.MAX_SLEEP_S))
