"""A live session held to the wall clock: it waits the clock out, and a message from a
networked input ends the wait so the next tick reads it at once. The wall clock and the
sleeps are the test's own (nothing here is timed); the input is a real UDP source on
loopback."""

from __future__ import annotations

import socket

import numpy as np
import pytest

from pbd.teach.keyboard import KeyboardSource
from pbd.teach.pacing import WallClockPace
from pbd.teach.session import TeachSession
from pbd.teach.sources import UdpPoseSource, stream_message

from .helpers import copy_examples, sim_cell


class Wall:
    """A wall clock that moves only when the test (or a sleep) moves it."""

    def __init__(self) -> None:
        self.now = 100.0
        self.slept: list[float] = []

    def __call__(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.slept.append(seconds)
        self.now += seconds


@pytest.fixture
def cell(tmp_path):
    cell, objects = sim_cell(copy_examples(tmp_path))
    yield cell, objects
    cell.close()


def test_a_session_ahead_of_the_wall_clock_sleeps_the_lead(cell) -> None:
    sim, objects = cell
    session = TeachSession(sim, objects, KeyboardSource(sim.clock.now))
    wall = Wall()
    pace = WallClockPace(session, wall=wall, sleep=wall.sleep)
    for _ in range(3):
        session.tick()  # 3 ticks of 10 ms on the cell, no wall time passed
    pace.wait()
    assert sum(wall.slept) == pytest.approx(0.03)  # a keyboard is not waited on
    assert pace.lead() == pytest.approx(0.0, abs=1e-9)
    pace.wait()  # caught up: nothing to wait
    assert len(wall.slept) == 2


def test_a_message_ends_the_wait_of_the_last_tick(cell) -> None:
    sim, objects = cell
    source = UdpPoseSource()
    try:
        session = TeachSession(sim, objects, source)
        wall = Wall()
        pace = WallClockPace(session, wall=wall, sleep=wall.sleep)
        for _ in range(3):
            session.tick()
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as out:
            out.sendto(stream_message(np.eye(4), False, 1.0), source.address)
        assert source.wait_for_input(30.0)  # it arrived (the receiving thread took it)
        pace.wait()
        # the lead beyond one tick is slept; the last tick's wait ended by the message
        assert wall.slept == [pytest.approx(0.02)]
        assert source.read() is not None
        assert not source.wait_for_input(0.05)  # read: nothing more to wait for
    finally:
        source.close()
