"""Input dispatch: each tick's teleoperation sample to the teleoperator, its buttons to
the session's actions.

A refused action (nothing in view, keyframes missing, the frame rules say no)
becomes a ``refused`` event, never an exception: the operator keeps going.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

from pbd.teach.demo import EventLog, TeachError
from pbd.teach.library import TeachRejected
from pbd.teach.sources import TeleopSample, TeleopSource
from pbd.teach.teleop import Teleoperator

REFUSALS = (TeachError, TeachRejected, ValueError)
"""What an action raises when it cannot be done now (told to the operator)."""


class InputDispatch:
    """Reads the input source once per tick and runs the buttons it pressed."""

    def __init__(
        self,
        source: TeleopSource,
        teleop: Teleoperator,
        actions: Mapping[str, Callable[[], object]],
        events: EventLog,
    ) -> None:
        self.source = source
        self.teleop = teleop
        self.actions = actions
        """Button name -> what it does."""
        self.events = events
        self.last_sample: TeleopSample | None = None

    def poll(self, now: float) -> None:
        """Read the source: feed its pose to the teleoperator, then press its buttons."""
        sample = self.source.read()
        if sample is None:
            return
        self.last_sample = sample
        self.teleop.feed(sample, now)
        for button in sorted(sample.buttons):
            self.press(button)

    def press(self, button: str) -> None:
        """Do what a button means (unknown buttons do nothing)."""
        action = self.actions.get(button)
        if action is None:
            return
        try:
            action()
        except REFUSALS as exc:
            self.events.emit("refused", f"{button}: {exc}")
