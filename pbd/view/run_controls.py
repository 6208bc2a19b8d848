"""The run's buttons in the viewer: Start, Yes / No to the open question, Pause,
Resume, Stop. Together they are an operator input of the engine
(:class:`pbd.operator.OperatorInput`): a click is queued on viser's thread and
handed to the engine at its next tick, on the engine's thread.

Only buttons that mean something now are enabled (``refresh`` reads the run's
status and question). With a :class:`~pbd.view.access.ViewerAccess` that
requires pairing, an unpaired browser's click is refused and counted, like
every other action of the page.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence

import viser

from pbd.operator import Command, OperatorRequest, Question, RunState
from pbd.view.access import ViewerAccess

LABELS = {
    Command.START: "Start",
    Command.YES: "Yes",
    Command.NO: "No",
    Command.PAUSE: "Pause",
    Command.RESUME: "Resume",
    Command.STOP: "Stop",
}


def enabled(command: Command, status: str, question: Question | None) -> bool:
    """Whether ``command`` means something in a run of ``status`` with ``question`` open."""
    if command is Command.START:
        return status == "ready"
    if command in (Command.YES, Command.NO):
        return status == "running" and question is not None
    if command is Command.PAUSE:
        return status == "running"
    if command is Command.RESUME:
        return status == "paused"
    return status in ("ready", "running", "paused")


class RunControls:
    """The *Run controls* panel: a question line and one button per command."""

    def __init__(self, server: viser.ViserServer, access: ViewerAccess | None = None) -> None:
        self.access = access or ViewerAccess(None)
        self._lock = threading.Lock()
        self._queued: list[OperatorRequest] = []
        self._shown: tuple[str, Question | None] | None = None
        with server.gui.add_folder("Run controls"):
            self.question = server.gui.add_markdown("No run attached")
            self.buttons = {}
            for command, label in LABELS.items():
                button = server.gui.add_button(label, disabled=True)
                button.on_click(self._clicked(command))
                self.buttons[command] = button

    def poll(self, state: RunState) -> Sequence[OperatorRequest]:
        """The clicks since the last poll (the engine's operator-input call)."""
        with self._lock:
            queued, self._queued = self._queued, []
        return queued

    def press(self, command: Command) -> None:
        """Press a button programmatically (what a permitted click does)."""
        with self._lock:
            self._queued.append(OperatorRequest(command, "viewer"))

    def refresh(self, status: str, question: Question | None) -> None:
        """Enable the buttons that apply and show the open question (cheap when unchanged)."""
        if self._shown == (status, question):
            return
        self._shown = (status, question)
        for command, button in self.buttons.items():
            button.disabled = not enabled(command, status, question)
        if question is not None and status == "running":
            self.question.content = f"**Question** ({question.label}): {question.message}"
        elif status == "ready":
            self.question.content = "**Ready**: press Start to run the task"
        else:
            self.question.content = f"Run **{status}**"

    def _clicked(self, command: Command):
        async def clicked(event: viser.GuiEvent) -> None:
            if not self.access.allows(event.client_id):
                self.access.refuse(event.client_id, f"the {LABELS[command]} button")
                return
            self.press(command)

        return clicked
