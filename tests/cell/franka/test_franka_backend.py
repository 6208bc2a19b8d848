"""The franka backend against franky-sim: libfranka's real protocol, MuJoCo physics.

Every assertion is on robot time and on state (the robot's, or MuJoCo's for
what the backend cannot see), never on wall-clock time.
"""

from __future__ import annotations

import json
import socket
import sys
from pathlib import Path

import numpy as np
import pytest
from franky_rig import FrankySim, open_franka_cell

from pbd import geometry
from pbd.cell.franka.limits import LIMITS, command_violations
from pbd.cell.interfaces import Cell, GoalRejected, JointGoal, PoseGoal

SCENE = Path(__file__).with_name("scene_server.py")
BOX = ("block", 0.55, 0.0, 0.0, 0.03, 0.04, 0.06, 0.0)
"""name, bottom centre x y z (m), size x y z (m), yaw (rad): 40 mm across the fingers."""


@pytest.fixture(scope="module")
def rig():
    command = [sys.executable, str(SCENE), "--box", *map(str, BOX)]
    with FrankySim(command, ready_port=1400) as sim:
        cell = open_franka_cell(sim.host)
        cell.arm.record_commands(True)
        try:
            yield sim, cell
        finally:
            cell.close()


@pytest.fixture(scope="module")
def cell(rig) -> Cell:
    return rig[1]


def mujoco_pose(sim: FrankySim, body: str) -> np.ndarray:
    """A body's position (m) in MuJoCo's physics state now."""
    with socket.create_connection((sim.host, 1400), 5.0) as s:
        s.sendall(b"poses\n")
        reply = s.makefile().readline()
    return np.array(json.loads(reply)[body][:3])


def settle(cell: Cell, timeout: float = 15.0) -> float:
    """Wait (robot time) until the arm arrives; returns the robot time it took."""
    start = cell.clock.now()
    while not cell.arm.progress().arrived:
        assert cell.clock.now() - start < timeout, f"not arrived: {cell.arm.progress()}"
        cell.clock.wait(0.02)
    return cell.clock.now() - start


def wait_gripper(cell: Cell, timeout: float = 10.0) -> None:
    start = cell.clock.now()
    while cell.gripper.status().moving:
        assert cell.clock.now() - start < timeout, "gripper still moving"
        cell.clock.wait(0.02)


def down_at(x: float, y: float, z: float) -> np.ndarray:
    """A TCP pose pointing down (fingers closing along world y)."""
    return geometry.transform(np.diag([1.0, -1.0, -1.0]), (x, y, z))


def test_our_kinematics_agree_with_the_robot(cell):
    assert cell.link.info["robot_mode"] in ("Idle", "Move")
    ours = cell.arm.tcp_pose()
    robot = cell.arm.measured_tcp_pose()
    assert np.linalg.norm(ours[:3, 3] - robot[:3, 3]) < 1e-3
    assert geometry.rotation_angle(ours[:3, :3], robot[:3, :3]) < 1e-3


def test_moves_to_a_pose_and_holds_it(cell):
    target = down_at(0.45, 0.12, 0.35)
    cell.arm.set_goal(PoseGoal(target))
    took = settle(cell)
    assert took > 0.2  # it moved on the robot's clock
    reached = cell.arm.measured_tcp_pose()
    assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) < 1e-3
    cell.arm.hold()
    cell.clock.wait(0.5)
    held = cell.arm.measured_tcp_pose()
    cell.clock.wait(1.0)
    assert cell.arm.at_rest()
    assert np.linalg.norm(cell.arm.measured_tcp_pose()[:3, 3] - held[:3, 3]) < 5e-4


def test_a_target_outside_the_workspace_is_refused_before_moving(cell):
    before = cell.arm.state().q
    with pytest.raises(GoalRejected, match="outside the cell's workspace"):
        cell.arm.set_goal(PoseGoal(down_at(0.45, 0.0, -0.05)))
    cell.clock.wait(0.1)
    assert np.max(np.abs(cell.arm.state().q - before)) < 1e-3


def test_closing_on_nothing_detects_no_object(cell):
    cell.gripper.move(0.08, 0.05)
    wait_gripper(cell)
    assert cell.gripper.status().width_m > 0.075
    cell.gripper.grasp(0.0, 0.05, 20.0)
    assert cell.gripper.status().moving
    wait_gripper(cell)
    status = cell.gripper.status()
    assert status.width_m < 0.002 and not status.object_detected


def test_grasps_and_lifts_a_box_in_mujoco(rig):
    sim, cell = rig
    name, x, y, z, _, sy, sz, _ = BOX
    cell.gripper.move(0.08, 0.05)
    cell.arm.set_goal(PoseGoal(down_at(x, y, 0.15)))
    settle(cell)
    wait_gripper(cell)
    cell.arm.set_goal(PoseGoal(down_at(x, y, z + sz - 0.02), speed=0.3))
    settle(cell)
    cell.gripper.grasp(sy, 0.05, 40.0)
    wait_gripper(cell)
    status = cell.gripper.status()
    assert status.object_detected
    assert abs(status.width_m - sy) < 0.003  # the fingers stopped on the box
    before = mujoco_pose(sim, name)
    cell.arm.set_goal(PoseGoal(down_at(x, y, 0.2), speed=0.3))
    settle(cell)
    lifted = mujoco_pose(sim, name)
    assert lifted[2] - before[2] > 0.15  # MuJoCo's box came up with the fingers
    cell.arm.set_goal(PoseGoal(down_at(x, y, z + sz - 0.018), speed=0.3))
    settle(cell)
    cell.gripper.move(0.08, 0.05)
    wait_gripper(cell)
    cell.arm.set_goal(PoseGoal(down_at(x, y, 0.2)))
    settle(cell)
    assert np.linalg.norm(mujoco_pose(sim, name)[:2] - [x, y]) < 0.005  # put back down


def test_every_command_sent_is_within_the_published_limits(cell):
    """Abrupt goal changes, a hold mid-motion, a joint goal: the signal stays legal."""
    cell.arm.set_goal(PoseGoal(down_at(0.4, -0.15, 0.3)))
    cell.clock.wait(0.3)
    cell.arm.set_goal(PoseGoal(down_at(0.5, 0.15, 0.4)))  # reversal mid-motion
    cell.clock.wait(0.3)
    cell.arm.hold()  # stop mid-motion
    cell.clock.wait(0.5)
    cell.arm.set_goal(JointGoal(cell.robot.home))
    settle(cell, timeout=20.0)
    cell.arm.hold()
    while not cell.arm.at_rest():
        cell.clock.wait(0.01)
    times, dq = cell.arm.recorded_commands()
    assert len(times) > 3000  # the whole module's motions, one command per robot cycle
    assert np.all(np.diff(times) > 0)
    assert np.max(np.abs(dq[-1])) < 1e-3  # at rest again: the check closes the stream at 0
    found = command_violations(times, dq, LIMITS["fr3"])
    assert found == [], found[:5]
    assert np.max(np.abs(dq)) > 0.1  # it did move


def test_the_limit_check_catches_a_step_command():
    t = np.arange(100) * 1e-3
    dq = np.zeros((100, 7))
    dq[50:, 0] = 0.05  # a 0.05 rad/s step: 50 rad/s² in one cycle
    found = command_violations(t, dq, LIMITS["fr3"])
    assert {v.quantity for v in found} == {"acceleration", "jerk"}
    assert all(v.joint == 0 for v in found)
