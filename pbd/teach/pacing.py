"""A live teach session paced to the wall clock, and woken by its input.

The simulated cell computes faster than time passes, so a session with a person at the
input is held to the wall clock: after each tick the loop waits until the wall clock
has caught up with the cell's. A networked input (UDP, WebSocket, the headset page)
ends that wait when a message arrives, once the cell is at most one tick ahead, so the
next tick reads it at once rather than up to a tick later (the arm is commanded within
a millisecond of the message, not within a tick). The cell then leads the wall clock by
at most two ticks. A real cell's clock paces itself (its ``wait`` blocks on the robot's
time); there the tick's own wait decides when the input is read.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from pbd.teach.session import TeachSession
from pbd.teach.sources import InputWaiter


class WallClockPace:
    """Holds a session's cell clock to the wall clock from the moment it is made."""

    def __init__(
        self,
        session: TeachSession,
        *,
        wall: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self.session = session
        self._wall, self._sleep = wall, sleep
        self._start, self._sim0 = wall(), session.cell.clock.now()

    def lead(self) -> float:
        """How far the cell's clock is ahead of the wall clock since the start, s."""
        return (self.session.cell.clock.now() - self._sim0) - (self._wall() - self._start)

    def wait(self) -> None:
        """Until the wall clock catches up, or an input message arrives with the cell at
        most one tick ahead."""
        lead, tick = self.lead(), self.session.options.tick_s
        if lead > tick:
            self._sleep(lead - tick)
            lead = tick
        if lead <= 0:
            return
        source = self.session.source
        if isinstance(source, InputWaiter):
            source.wait_for_input(lead)
        else:
            self._sleep(lead)
