"""Replaying a recording: the recorded joint states and gripper drive a display-only cell.

The cell is not simulated during a replay (no control steps): its arm's
joints and its gripper's opening are set to the recorded values at the
recorded pace, and the viewer redraws them.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from pbd.teach.recorder import Recording


def replay_in_viewer(
    recording: Recording,
    cell,
    redraw: Callable[[], None],
    *,
    speed: float = 1.0,
    sleep: Callable[[float], None] = time.sleep,
) -> int:
    """Play ``/joint_states`` and ``/gripper/joint_states`` into ``cell``; returns frames shown."""
    frames = [
        m for m in recording.messages if m.topic in ("/joint_states", "/gripper/joint_states")
    ]
    if not frames:
        return 0
    t0 = frames[0].log_time_ns
    start = time.monotonic()
    shown = 0
    for m in frames:
        due = (m.log_time_ns - t0) * 1e-9 / speed
        wait = due - (time.monotonic() - start)
        if wait > 0:
            sleep(wait)
        if m.topic == "/joint_states":
            cell.arm.q = np.array(m.data.position, dtype=float)
            redraw()
            shown += 1
        else:
            cell.gripper.width = float(m.data.position[0])
    return shown
