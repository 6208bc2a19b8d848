"""Move: to a named configuration, joint positions, a named pose or a pose in any frame."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pbd.bt.primitives.base import Phase, Primitive, StepFailure
from pbd.bt.primitives.clearance import transfer_phase
from pbd.bt.primitives.frames import pose_to_world
from pbd.cell.interfaces import JointGoal
from pbd.dsl.files import TaskFile
from pbd.dsl.steps import Move


class MoveBehaviour(Primitive):
    kind = "Move"
    step: Move

    task: TaskFile

    def plan(self) -> list[Phase]:
        step, arm = self.step, self.ctx.cell.arm
        if step.configuration is not None or step.joints is not None:
            q = np.asarray(self._joints(), dtype=float)
            if q.shape != (arm.model.nq,):
                raise StepFailure(
                    f"expected {arm.model.nq} joint positions for {arm.model.name}, found {q.size}"
                )
            if not arm.model.within_limits(q):
                raise StepFailure("joint target is outside the joint limits")
            goal = JointGoal(q, tolerance=step.tolerance.orientation, speed=step.speed)
            return [transfer_phase(self, "moving joints", lambda: goal, blend=step.blend)]
        pose = step.pose if step.pose is not None else self.task.poses[step.to]
        target = pose_to_world(self.ctx, pose)
        self.targets = lambda: {"move": target}
        tol = (step.tolerance.position, step.tolerance.orientation)
        rules = {"speed": step.speed, "tolerance": tol, "blend": step.blend}
        return [transfer_phase(self, "moving TCP", lambda: target, **rules)]

    def _joints(self) -> Sequence[float] | np.ndarray:
        """The step's joints, or its configuration: the task's own, else the cell's."""
        name = self.step.configuration
        if name is None:
            return self.step.joints
        if name in self.task.configurations:
            return self.task.configurations[name].joints
        if name in self.ctx.configurations:
            return self.ctx.configurations[name]
        raise StepFailure(f"configuration {name!r} is defined neither by the task nor by the cell")
