"""Robot model: shipped descriptions match the manufacturers' kinematics and limits."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from pbd.control.robot import RobotModel, builtin_urdf_path


def _mdh(a: float, alpha: float, d: float, theta: float) -> np.ndarray:
    """Craig's modified DH transform (Franka's published convention)."""
    ca, sa, ct, st = math.cos(alpha), math.sin(alpha), math.cos(theta), math.sin(theta)
    return np.array(
        [
            [ct, -st, 0, a],
            [st * ca, ct * ca, -sa, -d * sa],
            [st * sa, ct * sa, ca, d * ca],
            [0, 0, 0, 1],
        ]
    )


def _sdh(a: float, alpha: float, d: float, theta: float) -> np.ndarray:
    """Standard DH transform (UR's published convention)."""
    ca, sa, ct, st = math.cos(alpha), math.sin(alpha), math.cos(theta), math.sin(theta)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0, sa, ca, d],
            [0, 0, 0, 1],
        ]
    )


PANDA_MDH = [
    (0, 0, 0.333),
    (0, -math.pi / 2, 0),
    (0, math.pi / 2, 0.316),
    (0.0825, math.pi / 2, 0),
    (-0.0825, -math.pi / 2, 0.384),
    (0, math.pi / 2, 0),
    (0.088, math.pi / 2, 0),
]
UR5E_DH = [
    (0, math.pi / 2, 0.1625),
    (-0.425, 0, 0),
    (-0.3922, 0, 0),
    (0, math.pi / 2, 0.1333),
    (0, -math.pi / 2, 0.0997),
    (0, 0, 0.0996),
]


def test_panda_fk_matches_franka_dh_and_tcp_offset(panda: RobotModel) -> None:
    rng = np.random.default_rng(1)
    hand_to_flange = np.eye(4)
    c, s = math.cos(-math.pi / 4), math.sin(-math.pi / 4)
    hand_to_flange[:2, :2] = [[c, -s], [s, c]]
    for _ in range(20):
        q = rng.uniform(panda.q_min, panda.q_max)
        flange = np.eye(4)
        for (a, alpha, d), th in zip(PANDA_MDH, q, strict=True):
            flange = flange @ _mdh(a, alpha, d, th)
        flange = flange @ _mdh(0, 0, 0.107, 0)
        assert np.allclose(panda.frame_pose(q, panda.flange_frame), flange, atol=1e-12)
        tcp = flange @ hand_to_flange
        tcp[:3, 3] += tcp[:3, 2] * 0.1034
        assert np.allclose(panda.fk(q), tcp, atol=1e-12)


def test_panda_limits_are_the_published_ones(panda: RobotModel) -> None:
    assert panda.nq == 7
    assert panda.joint_names == [f"panda_joint{i}" for i in range(1, 8)]
    assert np.allclose(panda.q_max, [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
    assert np.allclose(panda.q_min, [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
    assert np.allclose(panda.v_max, [2.175] * 4 + [2.61] * 3)
    assert np.allclose(panda.a_max, [15, 7.5, 10, 12.5, 15, 20, 20])
    assert panda.within_limits(panda.home)
    # Ready pose: TCP pointing down in front of the robot.
    assert panda.fk(panda.home)[2, 2] == pytest.approx(-1.0)


def test_ur5e_fk_matches_universal_robots_dh(ur5e: RobotModel) -> None:
    rng = np.random.default_rng(2)
    base = np.diag([-1.0, -1.0, 1.0, 1.0])  # base_link is the DH base turned by pi
    for _ in range(20):
        q = rng.uniform(ur5e.q_min, ur5e.q_max)
        tool = base.copy()
        for (a, alpha, d), th in zip(UR5E_DH, q, strict=True):
            tool = tool @ _sdh(a, alpha, d, th)
        assert np.allclose(ur5e.frame_pose(q, "tool"), tool, atol=1e-12)
    assert ur5e.nq == 6 and ur5e.within_limits(ur5e.home)


@pytest.mark.parametrize("name", ["panda", "ur5e"])
def test_jacobian_is_the_local_world_aligned_derivative(name: str) -> None:
    model = RobotModel.builtin(name)
    q = model.home + 0.1
    J = model.jacobian(q)
    h = 1e-7
    T = model.fk(q)
    for i in range(model.nq):
        dq = np.zeros(model.nq)
        dq[i] = h
        T2 = model.fk(q + dq)
        lin = (T2[:3, 3] - T[:3, 3]) / h
        dR = (T2[:3, :3] @ T[:3, :3].T - np.eye(3)) / h
        ang = np.array([dR[2, 1], dR[0, 2], dR[1, 0]])
        assert np.allclose(J[:3, i], lin, atol=1e-5)
        assert np.allclose(J[3:, i], ang, atol=1e-5)
    pose, jac = model.kinematics(q)
    assert np.allclose(pose, T) and np.allclose(jac, J)


def test_link_poses_cover_the_visual_links(panda: RobotModel) -> None:
    poses = panda.link_poses(panda.home)
    assert {"panda_link0", "panda_link7", "panda_hand", "panda_leftfinger"} <= set(poses)
    assert np.allclose(poses["panda_link0"], np.eye(4))
    assert np.allclose(poses["panda_tcp"], panda.fk(panda.home))


def test_from_urdf_overrides_and_locking() -> None:
    path = builtin_urdf_path("panda")
    model = RobotModel.from_urdf(
        path,
        "panda_tcp",
        joints=[f"panda_joint{i}" for i in range(1, 8)],
        locked={"panda_finger_joint1": 0.04, "panda_finger_joint2": 0.04},
        v_max={"panda_joint1": 1.0},
        a_max=5.0,
        q_max=[2.0, 1.5, 2.0, -0.1, 2.0, 3.0, 2.0],
    )
    assert model.v_max[0] == 1.0 and model.v_max[1] == pytest.approx(2.175)
    assert np.all(model.a_max == 5.0)
    assert model.q_max[0] == 2.0 and model.model.upperPositionLimit[0] == 2.0
    # Open fingers move the finger links but not the TCP.
    assert np.allclose(model.fk(model.home), RobotModel.builtin("panda").fk(model.home))


def test_from_urdf_defaults_to_all_movable_joints(tmp_path: Path) -> None:
    text = builtin_urdf_path("ur5e").read_text().replace(' acceleration="10.0"', "")
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(text)
    model = RobotModel.from_urdf(urdf, "tool0", default_acceleration=3.0)
    assert model.nq == 6 and np.all(model.a_max == 3.0)
    assert np.allclose(model.home, 0.0)  # middle of symmetric ranges


def test_bad_inputs_raise_clear_errors(tmp_path: Path) -> None:
    path = builtin_urdf_path("panda")
    with pytest.raises(ValueError, match="frame 'nope'"):
        RobotModel.from_urdf(path, "nope", joints=["panda_joint1"])
    with pytest.raises(ValueError, match="unknown joints"):
        RobotModel.from_urdf(path, "panda_tcp", joints=["elbow"])
    with pytest.raises(ValueError, match="q_min < q_max"):
        RobotModel.from_urdf(
            path, "panda_tcp", joints=[f"panda_joint{i}" for i in range(1, 8)], q_max=-5.0
        )
    with pytest.raises(FileNotFoundError):
        RobotModel.from_urdf(tmp_path / "missing.urdf", "tool0")
    with pytest.raises(ValueError, match="unknown robot"):
        RobotModel.builtin("kuka")
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot name='x'><link name='a'/><joint name='j' type='revolute'>")
    with pytest.raises(ValueError, match="cannot load URDF"):
        RobotModel.from_urdf(broken, "a")
