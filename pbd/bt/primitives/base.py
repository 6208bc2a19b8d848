"""The lifecycle every primitive shares: phases advanced one tick at a time.

A primitive is a py_trees behaviour whose ``update()`` advances a small
state machine by one tick and never blocks. Each phase has a ``start`` (issue
a command: a motion goal, a gripper command) and a ``poll`` (is it done?);
a phase raises :class:`StepFailure` with a reason a person can act on.
``terminate()`` on preemption leaves the arm holding, never moving.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import py_trees
from py_trees.common import Status

from pbd.bt.context import RunContext
from pbd.cell.interfaces import GoalRejected, JointGoal, PoseGoal, TrajectoryGoal
from pbd.dsl.files import TaskFile
from pbd.geometry import Matrix


class StepFailure(Exception):
    """A primitive cannot complete; the message says why."""


FAILURES = (StepFailure, GoalRejected)
"""What ends a step as a failure with its message (a refused goal included)."""


def passing(ctx: RunContext) -> TrajectoryGoal | None:
    """The motion the arm is on if it may be blended into the next and has not arrived
    (a step that ended with it ended before the arm stopped)."""
    arm = ctx.cell.arm
    goal = arm.goal
    if isinstance(goal, TrajectoryGoal) and goal.blend > 0 and not arm.progress().arrived:
        return goal
    return None


PhaseKind = Literal["motion", "gripper", "looking", "waiting"]
"""What a phase spends its time on, for the run report's cycle-time shares."""


@dataclass
class Phase:
    """One stage of a primitive: ``start`` once, then ``poll`` each tick until True."""

    name: str
    start: Callable[[], None]
    poll: Callable[[], bool]
    kind: PhaseKind = "motion"
    takes_over: bool = False
    """Its start sends a motion that takes over from one the arm is still passing (a
    transfer); any other first phase of a step waits for the arm to arrive."""


@dataclass
class StepRecord:
    """What one execution of one step did (for the run report)."""

    pointer: str
    primitive: str
    label: str
    status: str
    started: float
    duration_s: float = 0.0
    message: str = ""
    line: int = 0
    time_s: dict[str, float] = field(default_factory=dict)
    """Active time by what it was spent on (``motion``, ``gripper``, ``looking``,
    ``waiting``), s."""


class Primitive(py_trees.behaviour.Behaviour):
    """Base of every primitive (Move, Grasp, Place, LookAt, Perceive, Wait, Confirm...).

    ``kind`` is the step type the primitive runs (checked against the registry).
    """

    kind = "Primitive"

    def __init__(
        self,
        ctx: RunContext,
        step,
        pointer: str,
        line: int,
        label: str,
        *,
        task: TaskFile | None = None,
    ) -> None:
        """``task``: the task the step belongs to (its named poses and configurations)."""
        super().__init__(name=label)
        self.ctx = ctx
        self.step = step
        self.task = task
        self.pointer = pointer
        self.line = line
        self.label = label
        self.phases: list[Phase] = []
        self.targets: Callable[[], dict[str, Matrix]] = dict
        """The world poses this execution aims at, by taught frame name (``grasp``: the
        TCP at the grasp, ``object``: the object's pose they were computed from); set by
        :meth:`plan`, read by the ROS 2 bridge (docs/ros2.md)."""
        self.record: StepRecord | None = None
        self.records: list[StepRecord] = []
        self._index = 0
        self._started_at = 0.0
        self._ticked_at = 0.0
        self._fail_message = ""

    # -- what subclasses provide ------------------------------------------------
    def plan(self) -> list[Phase]:
        """The phases of this execution, computed when the step starts."""
        raise NotImplementedError

    @property
    def timeout(self) -> float | None:
        return getattr(self.step, "timeout", None)

    # -- helpers for subclasses -------------------------------------------------
    def motion(self, name: str, goal_fn: Callable[[], PoseGoal | JointGoal]) -> Phase:
        """A phase that moves the arm to a goal computed when the phase starts."""
        arm = self.ctx.cell.arm

        def start() -> None:
            arm.set_goal(goal_fn())

        return Phase(name, start, lambda: arm.progress().arrived, "motion")

    def note(self, message: str) -> None:
        """Say what this execution did that the plan alone does not show (a retry that
        found its work done, a target corrected): kept in the run report's step."""
        if self.record is not None:
            self.record.message = message
        self.ctx.emit("note", self.pointer, self.label_now(), message)

    def label_now(self) -> str:
        """The label with for-each variables resolved (``Grasp $tray`` -> ``wafer_tray#2``)."""
        label = self.label
        for var, instance in self.ctx.bindings.items():
            label = label.replace(f"${var}", instance)
        return label

    # -- py_trees lifecycle -----------------------------------------------------
    def initialise(self) -> None:
        self._index = 0
        self._started_at = self.ctx.active_time()
        self._ticked_at = self._started_at
        self.record = StepRecord(
            self.pointer, self.kind, self.label_now(), "running", self.ctx.now(), line=self.line
        )
        self.records.append(self.record)
        self.ctx.emit("step_started", self.pointer, self.record.label)
        self.targets = dict
        try:
            self.phases = self.plan()
            if passing(self.ctx) is not None and not (self.phases and self.phases[0].takes_over):
                arm = self.ctx.cell.arm
                arrive = Phase("arriving", lambda: None, lambda: arm.progress().arrived)
                self.phases.insert(0, arrive)
            if self.phases:
                self.phases[0].start()
        except FAILURES as failure:
            self.phases = []
            self._fail_message = str(failure)
        else:
            self._fail_message = ""

    def update(self) -> Status:
        self._charge()
        if self._fail_message:
            return self._finish(Status.FAILURE, self._fail_message)
        try:
            while self._index < len(self.phases):
                phase = self.phases[self._index]
                self.feedback_message = phase.name
                if not phase.poll():
                    break
                self._index += 1
                if self._index < len(self.phases):
                    self.phases[self._index].start()
            else:
                return self._finish(Status.SUCCESS, "")
        except FAILURES as failure:
            return self._finish(Status.FAILURE, str(failure))
        elapsed = self.ctx.active_time() - self._started_at
        if self.timeout is not None and elapsed > self.timeout:
            phase = self.phases[self._index].name
            return self._finish(
                Status.FAILURE,
                f"timed out after {self.timeout:g} s while in '{phase}'{self._how_far()}",
            )
        return Status.RUNNING

    def _charge(self) -> None:
        """Charge the time since the last tick to what the current phase does."""
        now = self.ctx.active_time()
        if self.record is not None and self._index < len(self.phases):
            kind = self.phases[self._index].kind
            self.record.time_s[kind] = self.record.time_s.get(kind, 0.0) + now - self._ticked_at
        self._ticked_at = now

    def _how_far(self) -> str:
        """Where the arm was against its goal (a timeout's cause is often a goal the arm
        cannot quite reach), or nothing when it had arrived."""
        progress = self.ctx.cell.arm.progress()
        if progress.arrived:
            return ""
        if progress.joint_error > 0.0 and progress.position_error == 0.0:
            return f" (the arm {np.degrees(progress.joint_error):.1f} deg from its joint goal)"
        return (
            f" (the TCP {progress.position_error * 1000:.1f} mm, "
            f"{np.degrees(progress.orientation_error):.1f} deg from its goal)"
        )

    def _finish(self, status: Status, message: str) -> Status:
        self.feedback_message = message or status.value
        if status is Status.FAILURE:
            self.ctx.cell.arm.hold()
        return status

    def terminate(self, new_status: Status) -> None:
        record = self.record
        if record is None or record.status != "running":
            return
        record.duration_s = self.ctx.now() - record.started
        if new_status is Status.SUCCESS:
            record.status = "success"
            self.ctx.emit("step_succeeded", self.pointer, record.label)
        elif new_status is Status.FAILURE:
            record.status = "failure"
            record.message = self.feedback_message
            self.ctx.emit("step_failed", self.pointer, record.label, record.message)
        else:  # preempted: hold where we are
            record.status = "interrupted"
            self.ctx.cell.arm.hold()
            self.ctx.emit("step_interrupted", self.pointer, record.label)
