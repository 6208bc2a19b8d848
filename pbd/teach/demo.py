"""What every part of a teaching session shares: its options, the operator events it
tells and the actions it demonstrates.

Every part of the session (grip, keyframes, registration, saving) reports
through one :class:`EventLog`, so the events reach the listeners (recorder,
terminal view) in the order they happened, stamped on the cell's clock.
"""

from __future__ import annotations

import logging
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from pbd.geometry import Matrix

log = logging.getLogger("pbd.teach.session")


@dataclass(frozen=True)
class TeachOptions:
    """How the demonstration grasp closes and how often the session looks."""

    force: float | None = None
    """Grasp force, N (default: the object's taught force, else derived from the part:
    :mod:`pbd.teach.grasp_force`)."""
    closing_speed: float = 0.02
    pressure_window: float = 0.3
    """Seconds of tactile readings, once the squeeze has settled, that give the range."""
    perceive_hz: float = 5.0
    tick_s: float = 0.01


class TeachError(Exception):
    """An operator action that cannot be done now (the message says why and what to do)."""


@dataclass(frozen=True)
class OperatorEvent:
    """Something that happened in the session (shown, recorded, stamped on the cell clock)."""

    time: float
    kind: str
    message: str


@dataclass(frozen=True)
class DemoAction:
    """One step of the demonstrated task."""

    kind: str
    """perceive, grasp or place."""
    instance_id: str = ""
    target_id: str = ""
    types: tuple[str, ...] = ()
    world_T_tcp: Matrix | None = None
    seen: tuple[str, ...] = ()
    """A perceive's instances in view when it was pressed (the held one left out)."""


class EventLog:
    """The session's recent operator events and who listens to them."""

    def __init__(self, now: Callable[[], float], keep: int = 200) -> None:
        self._now = now
        self.events: deque[OperatorEvent] = deque(maxlen=keep)
        self.listeners: list[Callable[[OperatorEvent], None]] = []

    def emit(self, kind: str, message: str) -> None:
        ev = OperatorEvent(self._now(), kind, message)
        self.events.append(ev)
        log.info("teach %s: %s", kind, message)
        for listener in self.listeners:
            listener(ev)
