"""Wait a fixed time, or for the operator's confirmation."""

from __future__ import annotations

from pbd.bt.primitives.base import Phase, Primitive
from pbd.dsl.steps import Confirm, Wait


class WaitBehaviour(Primitive):
    kind = "Wait"
    step: Wait

    @property
    def timeout(self) -> float | None:
        return None

    def plan(self) -> list[Phase]:
        start = self.ctx.active_time()
        duration = self.step.duration
        return [Phase("waiting", lambda: None, lambda: self.ctx.active_time() - start >= duration)]


class ConfirmBehaviour(Primitive):
    kind = "Confirm"
    step: Confirm

    def plan(self) -> list[Phase]:
        def ask() -> None:
            self.ctx.emit("operator", self.pointer, self.label_now(), self.step.message)

        def answered() -> bool:
            if self.ctx.confirmations > 0:
                self.ctx.confirmations -= 1
                return True
            return False

        return [Phase("waiting for the operator", ask, answered)]
