"""The shared-memory layouts between the link, the control law and the engine's process.

The state block is what the link publishes every robot cycle; the command
slot is what the control law answers it with.
"""

from __future__ import annotations

import numpy as np

JOINTS = 7
"""A Franka arm's joints (every per-joint run below is this long)."""

# -- the state block (link -> control law, engine) ---------------------------------------
TIME, Q, O_T_EE, WRENCH, CMD, CMD_ACC = (
    0, slice(1, 8), slice(8, 24), slice(24, 30), slice(30, 37), slice(37, 44),
)  # fmt: skip
"""Robot time; measured q; O_T_EE (column-major); the external wrench; the joint
velocity and acceleration the link sent in this cycle."""
DQ_WINDOW = 10
"""Cycles the published joint velocity is averaged over. franky-sim's joint-velocity
servo rings on the light wrist joint (period 2 ms, ±0.08 rad/s at rest, measured);
the mean over 10 ms removes it and lags a real robot's clean signal by 5 ms."""
DQ_RING = 44
"""Where the last DQ_WINDOW measured joint velocities start (JOINTS each, the newest
overwriting the oldest): the readers average them, not the robot's loop."""
STATE_SIZE = DQ_RING + JOINTS * DQ_WINDOW

# -- the command slot (control law -> link) ----------------------------------------------
FROM_TIME, VELOCITY, ACCELERATION, LAW_STEP = 0, slice(1, 8), slice(8, 15), 15
"""The robot time of the state the command answers; the next joint velocity and its
acceleration (the jerk-limited filter's state); the law's compute time (s)."""
SLOT_SIZE = 16


def joint_velocity(state: np.ndarray) -> np.ndarray:
    """The measured joint velocity, averaged over the last DQ_WINDOW cycles."""
    return state[DQ_RING:].reshape(DQ_WINDOW, JOINTS).mean(axis=0)
