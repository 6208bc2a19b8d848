"""A pose stream that stalls mid-move and resumes keeps the hand-to-TCP offset it had.

The deadman holds the robot while the stream is silent; when it comes back (the
clutch still held) the robot finishes the move and then follows the hand with the
mapping latched when the operator engaged, not one shifted by the robot's lag at the
stall and by the hand's motion during it. Driven through the Teleoperator itself and
through a real WebSocket stream on loopback (the XR page's and ``ws://``'s source).
"""

from __future__ import annotations

import numpy as np
import pytest
from websockets.sync.client import connect

from pbd.teach.sources import TeleopSample, WebSocketPoseSource, stream_message
from pbd.teach.teleop import TeleopConfig, Teleoperator

from .helpers import EXAMPLES, sim_cell

DT = 0.01
SPEED = 0.06  # m/s of the hand along x
MOVE_S, STALL_S, AFTER_S = 1.0, 0.5, 2.0


@pytest.fixture
def cell():
    c, _ = sim_cell(EXAMPLES)
    yield c
    c.close()


def hand(t: float) -> np.ndarray:
    """The hand moves along x for MOVE_S + STALL_S (the stall hides its last part), then stops."""
    pose = np.eye(4)
    pose[0, 3] = SPEED * min(t, MOVE_S + STALL_S)
    return pose


def run(cell, tel: Teleoperator, send) -> np.ndarray:
    """Move, stall (nothing sent), resume; ``send(sample)`` returns the sample the
    teleoperator gets (or None). Returns the TCP's offset from the mapping at the end."""
    t0 = cell.clock.now()
    tcp0 = cell.arm.tcp_pose()
    total = MOVE_S + STALL_S + AFTER_S
    while cell.clock.now() - t0 < total:
        now = cell.clock.now()
        t = now - t0
        stalled = MOVE_S <= t < MOVE_S + STALL_S
        if not stalled:
            sample = send(TeleopSample(hand(t), frozenset(), True, now))
            if sample is not None:
                tel.feed(sample, now)
        tel.step(now, DT)
        cell.clock.wait(DT)
    expected = tcp0[:3, 3] + hand(total)[:3, 3]
    return cell.arm.tcp_pose()[:3, 3] - expected


def test_a_stalled_stream_resumes_without_an_offset(cell) -> None:
    events = []
    tel = Teleoperator(cell.arm, TeleopConfig(timeout=0.2), on_event=events.append)
    offset = run(cell, tel, lambda sample: sample)
    kinds = [e.kind for e in events]
    assert "hold" in kinds and "resumed" in kinds and "relatched" not in kinds
    assert np.linalg.norm(offset) <= 1e-3, f"offset after the stall: {offset * 1000} mm"


def test_a_stalled_websocket_stream_resumes_without_an_offset(cell) -> None:
    src = WebSocketPoseSource("127.0.0.1", 0)
    host, port = src.address
    tel = Teleoperator(cell.arm, TeleopConfig(timeout=0.2))
    sent = 0
    try:
        with connect(f"ws://{host}:{port}/", open_timeout=30) as ws:

            def send(sample: TeleopSample) -> TeleopSample | None:
                nonlocal sent
                ws.send(stream_message(sample.pose, sample.engaged, sample.stamp))
                sent += 1
                assert src.inbox.wait_handled(sent, 60.0), "message not taken in"
                return src.read()

            offset = run(cell, tel, send)
    finally:
        src.close()
    assert src.stats.dropped == 0
    assert np.linalg.norm(offset) <= 1e-3, f"offset after the stall: {offset * 1000} mm"


def test_a_stream_back_far_from_where_the_robot_held_relatches_there(cell) -> None:
    """Past one accepted step, resuming the latch would be a jump: it re-latches."""
    events = []
    tel = Teleoperator(cell.arm, TeleopConfig(timeout=0.1), on_event=events.append)
    for _ in range(50):
        now = cell.clock.now()
        tel.feed(TeleopSample(np.eye(4), frozenset(), True, now), now)
        tel.step(now, DT)
        cell.clock.wait(DT)
    for _ in range(30):  # silent
        tel.step(cell.clock.now(), DT)
        cell.clock.wait(DT)
    held = cell.arm.tcp_pose()
    far = np.eye(4)
    far[1, 3] = 0.2
    for _ in range(50):
        now = cell.clock.now()
        tel.feed(TeleopSample(far, frozenset(), True, now), now)
        tel.step(now, DT)
        cell.clock.wait(DT)
    assert "relatched" in [e.kind for e in events]
    assert np.linalg.norm(cell.arm.tcp_pose()[:3, 3] - held[:3, 3]) <= 1e-3
