"""Faults of the franka backend become clear errors, the robot holds, recovery resumes.

franky-sim raises no reflexes, so the faults made here are the ones a test can
cause for real: nobody listening, the server gone, the client paused past its
deadline.
"""

from __future__ import annotations

import json
import os
import signal
import time

import numpy as np
import pytest
from examples_copy import copy_examples_to
from franky_rig import FrankySim, _free_loopback_host, open_franka_cell
from typer.testing import CliRunner

from pbd.cell.errors import CellError
from pbd.cell.franka.errors import FrankaFault, FrankaUnavailable
from pbd.cell.interfaces import PoseGoal
from pbd.cli import app


def test_nobody_listening_is_a_clear_error():
    host = _free_loopback_host()
    with pytest.raises(FrankaUnavailable, match=f"cannot connect to the Franka at {host}"):
        open_franka_cell(host)


def test_a_lost_connection_fails_the_wait_and_refuses_goals():
    with FrankySim() as sim:
        cell = open_franka_cell(sim.host, gripper=False)
        try:
            cell.clock.wait(0.1)
            sim.stop()
            with pytest.raises(FrankaFault, match=f"Franka at {sim.host}") as raised:
                for _ in range(2000):
                    cell.clock.wait(0.05)
            assert isinstance(raised.value, CellError)  # the engine fails the step with it
            with pytest.raises(FrankaFault):
                cell.arm.set_goal(PoseGoal(cell.arm.tcp_pose()))
        finally:
            cell.close()


def test_a_missed_deadline_stops_the_arm_and_recovery_resumes():
    with FrankySim() as sim:
        cell = open_franka_cell(sim.host, gripper=False, deadline_ms=100.0)
        try:
            target = cell.arm.tcp_pose()
            target[:3, 3] += (0.0, 0.15, 0.0)
            cell.arm.set_goal(PoseGoal(target))
            cell.clock.wait(0.2)  # moving
            pid = cell.link.process.pid
            os.kill(pid, signal.SIGSTOP)  # the client misses its deadlines while the
            try:  # server's robot time goes on (>= 0.3x real time: > 300 ms in 1 s)
                time.sleep(1.0)
            finally:
                os.kill(pid, signal.SIGCONT)
            with pytest.raises(FrankaFault, match=r"missed deadline: .* without a command"):
                for _ in range(200):
                    cell.clock.wait(0.05)
            time.sleep(0.5)
            q = cell.arm.state().q
            time.sleep(0.5)
            assert np.max(np.abs(cell.arm.state().q - q)) < 2e-3  # stopped and holding
            cell.recover()  # libfranka's automatic error recovery, a new motion from rest
            cell.arm.set_goal(PoseGoal(target))
            deadline = cell.clock.now() + 15.0
            while not cell.arm.progress().arrived:
                assert cell.clock.now() < deadline, cell.arm.progress()
                cell.clock.wait(0.05)
        finally:
            cell.close()


def _cell_file(tmp_path, host: str):
    from franky_rig import franka_cell_file

    path = tmp_path / "cell.json"
    data = franka_cell_file(host, gripper=False).model_dump(mode="json", exclude_none=True)
    path.write_text(json.dumps(data), encoding="utf-8")
    return path


def test_cell_check_reports_the_robot_and_exits_0(tmp_path):
    with FrankySim() as sim:
        result = CliRunner().invoke(app, ["cell", "check", str(_cell_file(tmp_path, sim.host))])
    assert result.exit_code == 0, result.output
    assert "robot_mode" in result.output and "pylibfranka" in result.output
    assert sim.host in result.output


def test_cell_check_without_a_robot_exits_2(tmp_path):
    host = _free_loopback_host()
    result = CliRunner().invoke(app, ["cell", "check", str(_cell_file(tmp_path, host))])
    assert result.exit_code == 2
    assert f"cannot connect to the Franka at {host}" in result.output
    assert "Traceback" not in result.output


def test_pbd_run_without_a_robot_says_so_once_and_no_child_prints_a_traceback(tmp_path):
    """The link and control-law processes start while the parent learns that nobody is
    at the address; the parent reports it (exit 2), its children end quietly."""
    import subprocess
    import sys

    examples = tmp_path / "examples"
    copy_examples_to(examples)
    host = _free_loopback_host()
    cell = examples / "cells" / "franka_fr3.json"
    data = json.loads(cell.read_text(encoding="utf-8"))
    data["franka"]["host"] = host
    cell.write_text(json.dumps(data), encoding="utf-8")
    done = subprocess.run(
        [sys.executable, "-c", "from pbd.cli import main; main()", "run",
         str(examples / "wafer_tray_stacking.json"), "--cell", str(cell)],
        capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert f"cannot connect to the Franka at {host}" in done.stderr
    assert "Traceback" not in done.stderr + done.stdout
    assert done.stderr.count("cannot connect") == 1
