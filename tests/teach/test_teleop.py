"""Relative teleoperation: clutch re-latch without a jump, deadman hold, jump rejection, box."""

from __future__ import annotations

import numpy as np
import pytest

from pbd import geometry
from pbd.control.safety import SafetyLimits
from pbd.teach.sources import TeleopSample
from pbd.teach.teleop import Clutch, TeleopConfig, Teleoperator

from .helpers import EXAMPLES, sim_cell

DT = 0.01


@pytest.fixture
def cell():
    c, _ = sim_cell(EXAMPLES)
    yield c
    c.close()


def drive(cell, tel, device_at, seconds, engaged=True, send=True):
    """Tick for ``seconds``; ``device_at(t)`` gives the controller pose; returns TCP poses."""
    poses = []
    for _ in range(round(seconds / DT)):
        now = cell.clock.now()
        if send:
            tel.feed(TeleopSample(device_at(now), frozenset(), engaged, now), now)
        tel.step(now, DT)
        cell.clock.wait(DT)
        poses.append(cell.arm.tcp_pose())
    return poses


def moved(p, dx=0.0, dy=0.0, dz=0.0, rz=0.0):
    out = p.copy()
    out[:3, 3] += (dx, dy, dz)
    out[:3, :3] = geometry.axis_angle((0, 0, 1), rz) @ out[:3, :3]
    return out


def test_clutch_target_is_the_latched_pose_and_follows_world_motion():
    clutch = Clutch()
    tcp = geometry.transform(geometry.axis_angle((1, 0, 0), np.pi), (0.4, 0.0, 0.4))
    device = geometry.transform(geometry.axis_angle((0, 1, 1), 0.7), (1.0, 2.0, 1.5))
    clutch.engage(device, tcp)
    assert np.allclose(clutch.target(device), tcp)
    target = clutch.target(moved(device, dx=0.05, rz=0.2))
    assert np.allclose(target[:3, 3], tcp[:3, 3] + (0.05, 0, 0))
    assert np.allclose(target[:3, :3], geometry.axis_angle((0, 0, 1), 0.2) @ tcp[:3, :3])


def test_pause_and_resume_relatch_without_a_jump(cell):
    events = []
    tel = Teleoperator(cell.arm, on_event=events.append)
    start = np.eye(4)
    drive(cell, tel, lambda t: moved(start, dx=min(t, 1.0) * 0.05, rz=min(t, 1.0) * 0.2), 2.5)
    assert tel.gain_set == "fast"
    # paused: the controller wanders off; the robot does not follow
    before = cell.arm.tcp_pose()
    far = moved(start, dx=0.3, dy=-0.2, rz=-1.0)
    drive(cell, tel, lambda t: far, 1.0, engaged=False)
    paused = cell.arm.tcp_pose()
    assert np.linalg.norm(paused[:3, 3] - before[:3, 3]) < 0.003
    # resume from there: no jump
    after = drive(cell, tel, lambda t: far, 1.0)
    for pose in after:
        assert np.linalg.norm(pose[:3, 3] - paused[:3, 3]) <= 1e-3
        assert geometry.rotation_angle(pose[:3, :3], paused[:3, :3]) <= 0.01
    # and the controller's motion from the new latch is followed
    drive(cell, tel, lambda t: moved(far, dz=0.04), 2.5)
    assert cell.arm.tcp_pose()[2, 3] - paused[2, 3] == pytest.approx(0.04, abs=1e-3)
    assert [e.kind for e in events].count("engaged") == 2
    assert "paused" in [e.kind for e in events]


def test_input_timeout_holds_the_robot(cell):
    events = []
    tel = Teleoperator(cell.arm, TeleopConfig(timeout=0.1), on_event=events.append)
    t0 = cell.clock.now()
    # moving at speed, then the stream stops
    drive(cell, tel, lambda t: moved(np.eye(4), dx=(t - t0) * 0.1), 0.6)
    assert tel.mode == "teleop"
    at_loss = cell.arm.tcp_pose()
    poses = drive(cell, tel, None, 1.5, send=False)
    assert tel.mode == "hold"
    assert "hold" in [e.kind for e in events]
    assert np.max(np.abs(cell.arm.qdot)) < 1e-3
    travelled = np.linalg.norm(poses[-1][:3, 3] - at_loss[:3, 3])
    assert travelled < 0.05  # braked, not kept going to the 0.1 m/s target
    # the stream comes back with the controller elsewhere: re-latch, no jump
    rest = cell.arm.tcp_pose()
    back = drive(cell, tel, lambda t: moved(np.eye(4), dx=0.5), 0.5)
    assert "relatched" in [e.kind for e in events]
    assert max(np.linalg.norm(p[:3, 3] - rest[:3, 3]) for p in back) <= 1e-3


def test_a_jump_of_the_controller_is_rejected(cell):
    events = []
    tel = Teleoperator(cell.arm, TeleopConfig(max_step_m=0.02), on_event=events.append)
    start = cell.arm.tcp_pose()
    drive(cell, tel, lambda t: np.eye(4), 0.3)
    drive(cell, tel, lambda t: moved(np.eye(4), dy=0.3), 0.5)  # tracking glitch: teleported
    assert tel.rejected > 0 and "jump_rejected" in [e.kind for e in events]
    assert np.linalg.norm(cell.arm.tcp_pose()[:3, 3] - start[:3, 3]) < 1e-3


def test_workspace_box_clamps_the_target(cell):
    base_z = cell.arm.tcp_pose()[2, 3]
    limits = SafetyLimits(
        workspace_min=(-0.9, -0.9, base_z - 0.05), workspace_max=(0.9, 0.9, base_z + 0.02)
    )
    tel = Teleoperator(cell.arm, TeleopConfig(limits=limits))
    t0 = cell.clock.now()
    drive(cell, tel, lambda t: moved(np.eye(4), dz=min(t - t0, 1.0) * 0.2), 3.0)
    assert tel.target is not None and tel.target[2, 3] == pytest.approx(base_z + 0.02)
    assert cell.arm.tcp_pose()[2, 3] <= base_z + 0.02 + 5e-4


def test_gains_switch_slow_far_fast_near(cell):
    tel = Teleoperator(cell.arm)
    drive(cell, tel, lambda t: np.eye(4), 0.1)
    tel.feed(
        TeleopSample(moved(np.eye(4), dx=0.045), frozenset(), True, cell.clock.now()),
        cell.clock.now(),
    )
    seen = set()
    for _ in range(300):
        now = cell.clock.now()
        tel.feed(TeleopSample(moved(np.eye(4), dx=0.045), frozenset(), True, now), now)
        tel.step(now, DT)
        cell.clock.wait(DT)
        seen.add(tel.gain_set)
    assert seen == {"slow", "fast"} and tel.gain_set == "fast"


def test_a_glitch_is_one_event_and_the_next_good_sample_is_followed(cell):
    events = []
    tel = Teleoperator(cell.arm, TeleopConfig(max_step_m=0.02), on_event=events.append)
    drive(cell, tel, lambda t: np.eye(4), 0.2)
    drive(cell, tel, lambda t: moved(np.eye(4), dy=0.3), 0.05)  # 5 samples off, under timeout
    drive(cell, tel, lambda t: moved(np.eye(4), dz=0.01), 1.5)  # tracking is back
    assert tel.rejected == 5
    assert [e.kind for e in events].count("jump_rejected") == 1
    assert tel.mode == "teleop"
