"""The control law runs beside the link: a late, stalled or dead law never costs the robot
a deadline. The link answers every state; without the law's command it brakes within the
published limits, and a law silent for more than 100 ms (or gone) faults the motion.

The stalls are real: the law's process is stopped with SIGSTOP (or killed) mid-motion.
"""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest
from franky_rig import FrankySim, open_franka_cell

from pbd.cell.franka import layout
from pbd.cell.franka.errors import FrankaFault
from pbd.cell.franka.limits import LIMITS, command_violations
from pbd.cell.interfaces import Cell, PoseGoal


def _moving(cell: Cell, dy: float = 0.15) -> np.ndarray:
    """Send the arm 15 cm along y and let it get going; the target."""
    target = cell.arm.tcp_pose()
    target[:3, 3] += (0.0, dy, 0.0)
    cell.arm.set_goal(PoseGoal(target))
    cell.clock.wait(0.2)
    return target


def _stall_law(cell: Cell, seconds: float) -> None:
    pid = cell.link.info["law_pid"]
    os.kill(pid, signal.SIGSTOP)
    try:
        time.sleep(seconds)
    finally:
        os.kill(pid, signal.SIGCONT)


def _arrive(cell: Cell, timeout: float = 15.0) -> None:
    deadline = cell.clock.now() + timeout
    while not cell.arm.progress().arrived:
        assert cell.clock.now() < deadline, cell.arm.progress()
        cell.clock.wait(0.05)


def _legal(cell: Cell) -> None:
    """Every command recorded within the limits, up to rest (the check closes at zero)."""
    if cell.link.fault is None:
        cell.arm.hold()
        while not cell.arm.at_rest():
            cell.clock.wait(0.05)
    else:  # the motion ends once the link's braking has reached rest (then nothing moves)
        while np.any(cell.link.snapshot()[layout.CMD] != 0.0):
            time.sleep(0.05)
    times, dq = cell.arm.recorded_commands()
    found = command_violations(times, dq, LIMITS["fr3"])
    assert found == [], found[:5]


def _braking_run(cell: Cell) -> tuple[np.ndarray, np.ndarray]:
    """The commanded joint speeds over the longest run of braking steps recorded (the
    link's own, sent without a command from the law), and which cycles braked."""
    _, dq = cell.arm.recorded_commands()
    braked = np.isnan(cell.arm.recorded_timing()[:, 4])
    edges = np.flatnonzero(np.diff(np.concatenate([[0], braked.astype(int), [0]])))
    starts, ends = edges[0::2], edges[1::2]  # each run of braking steps: [start, end)
    k = int(np.argmax(ends - starts)) if len(starts) else 0
    run = slice(starts[k], ends[k]) if len(starts) else slice(0, 0)
    return np.linalg.norm(dq[run], axis=1), braked


@pytest.fixture
def cell():
    """A fresh franky-sim and Franka cell (no Hand), recording every command sent."""
    with FrankySim() as sim:
        cell = open_franka_cell(sim.host, gripper=False)
        try:
            cell.arm.record_commands(True)
            yield cell
        finally:
            cell.close()


def _until_fault(cell: Cell, pattern: str) -> None:
    """Wait (robot time) for the link's fault, which must match ``pattern``."""
    with pytest.raises(FrankaFault, match=pattern):
        for _ in range(200):
            cell.clock.wait(0.05)


def test_a_law_stalled_briefly_brakes_and_the_motion_goes_on(cell):
    _moving(cell)
    _stall_law(cell, 0.05)  # robot time never runs ahead of wall time: < 100 ms
    _arrive(cell)  # no fault: the law went on from the braking steps
    speeds, braked = _braking_run(cell)
    assert len(speeds) >= 5, f"longest braking run {len(speeds)} cycles"
    assert speeds[-1] < speeds[0]  # the link slowed the arm while the law was out
    assert not braked[-100:].all()  # the law's commands again at the end
    _legal(cell)


def test_a_law_silent_too_long_stops_the_arm_and_recovery_resumes(cell):
    target = _moving(cell)
    _stall_law(cell, 1.0)  # >= 0.3x real time: > 300 ms of robot time (allowed 100)
    _until_fault(cell, r"control law sent no command for \d+ ms")
    _legal(cell)  # the link brakes by itself, within the limits
    cell.recover()
    cell.arm.set_goal(PoseGoal(target))
    _arrive(cell)


def test_a_dead_law_stops_the_arm_and_recovery_says_why_it_cannot(cell):
    _moving(cell)
    os.kill(cell.link.info["law_pid"], signal.SIGKILL)
    _until_fault(cell, "the control-law process ended")
    _legal(cell)
    with pytest.raises(FrankaFault, match="open the cell again"):
        cell.recover()
