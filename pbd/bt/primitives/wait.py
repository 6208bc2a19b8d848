"""Wait a fixed time, or for the operator's confirmation."""

from __future__ import annotations

from py_trees.common import Status

from pbd.bt.primitives.base import Phase, Primitive, StepFailure
from pbd.dsl.steps import Confirm, Wait
from pbd.operator import Command, OperatorRequest, Question


class WaitBehaviour(Primitive):
    kind = "Wait"
    step: Wait

    @property
    def timeout(self) -> float | None:
        return None

    def plan(self) -> list[Phase]:
        ctx, duration = self.ctx, self.step.duration
        began = {"at": 0.0}  # when the wait begins (after the arm arrives, if it is moving)

        def begin() -> None:
            began["at"] = ctx.active_time()

        return [
            Phase("waiting", begin, lambda: ctx.active_time() - began["at"] >= duration, "waiting")
        ]


class ConfirmBehaviour(Primitive):
    """Ask the operator and wait for the answer: yes succeeds, no fails the step.

    The step's ``timeout`` counts wall time (paused time excluded): a person
    must meet it, and simulated time may run many times faster than the wall.
    """

    kind = "Confirm"
    step: Confirm

    @property
    def timeout(self) -> float | None:
        return None  # not simulated time: counted in wall time by the phase itself

    def plan(self) -> list[Phase]:
        ctx, message = self.ctx, self.step.message
        asked_at = [0.0]

        def ask() -> None:
            ctx.question = Question(self.pointer, self.label_now(), message)
            ctx.answer = None
            asked_at[0] = ctx.active_wall_time()
            ctx.emit("operator", self.pointer, self.label_now(), message)

        def answered() -> bool:
            if ctx.confirmations > 0:
                ctx.confirmations -= 1
                self._answered(OperatorRequest(Command.YES, "engine.confirm()"))
                return True
            answer = ctx.answer
            if answer is None:
                waited = ctx.active_wall_time() - asked_at[0]
                limit = self.step.timeout
                if limit is not None and waited > limit:
                    raise StepFailure(f"no answer to {message!r} within {limit:g} s (wall time)")
                return False
            if answer.reason:  # nobody answered: no answer event
                ctx.question = ctx.answer = None
                raise StepFailure(f"no operator can answer {message!r}: {answer.reason}")
            self._answered(answer)
            if answer.command is Command.YES:
                return True
            raise StepFailure(f"the operator answered no to {message!r} ({answer.by})")

        return [Phase("waiting for the operator", ask, answered, "waiting")]

    def _answered(self, answer: OperatorRequest) -> None:
        self.ctx.question = None
        self.ctx.answer = None
        word = "yes" if answer.command is Command.YES else "no"
        self.ctx.emit("operator_answered", self.pointer, self.label_now(), word, by=answer.by)

    def terminate(self, new_status: Status) -> None:
        if self.ctx.question is not None and self.ctx.question.pointer == self.pointer:
            self.ctx.question = None  # interrupted or failed: nothing is asked any more
            self.ctx.answer = None
        super().terminate(new_status)
