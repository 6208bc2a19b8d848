"""Hand-eye calibration on pairs from the sim camera rendering a board from known poses
through a known mount."""

from __future__ import annotations

import numpy as np
import pytest

from pbd.geometry import axis_angle, invert, rotation_angle, transform
from pbd.perception import CameraModel, SimCamera, SimScene
from pbd.perception.board import AprilGrid
from pbd.perception.calibration import board_pose, find_board
from pbd.perception.handeye import METHODS, HandEyeFailed, solve_hand_eye

from .scenes import board_views

CAMERA = CameraModel(640, 480, 540.0, 540.0, 319.5, 239.5, (-0.12, 0.02, 0.0, 0.0, 0.0))
BOARD = AprilGrid()
# A camera 8 cm ahead of the flange, offset and turned: what the solver must find.
MOUNT = transform(axis_angle([0.2, -0.3, 1.0], np.radians(95.0)), (0.031, -0.012, 0.082))
# The board lies on the table in front of the robot.
BASE_T_BOARD = transform(axis_angle([0, 0, 1], 0.4), (0.45, -0.1, 0.02))


@pytest.fixture(scope="module")
def pairs():
    sim = SimCamera(CAMERA, rng=np.random.default_rng(5))
    scene = SimScene(objects=[BOARD.sim_object(BASE_T_BOARD)])
    flanges, boards = [], []
    for pose in board_views(BOARD, CAMERA, 12, seed=7, spread=0.5):
        base_T_camera = BASE_T_BOARD @ pose
        view = find_board(sim.render(scene, base_T_camera), BOARD)
        camera_T_board, rms = board_pose(view, CAMERA)
        assert rms < 0.2
        flanges.append(base_T_camera @ invert(MOUNT))
        boards.append(camera_T_board)
    return flanges, boards


def corners() -> np.ndarray:
    return np.vstack([BOARD.object_points(i) for i in BOARD.ids])


def test_the_mount_is_recovered_to_a_millimetre_and_a_tenth_of_a_degree(pairs):
    result = solve_hand_eye(*pairs, board_points=corners())
    x = result.flange_T_camera
    assert np.linalg.norm(x[:3, 3] - MOUNT[:3, 3]) * 1e3 < 1.0
    assert np.degrees(rotation_angle(x[:3, :3], MOUNT[:3, :3])) < 0.1
    assert set(result.methods) == set(METHODS)
    assert result.residual_mm == min(m.residual_mm for m in result.methods.values())
    assert result.residual_mm < 0.5 and result.pairs == 12
    board = result.base_T_board
    assert np.linalg.norm(board[:3, 3] - BASE_T_BOARD[:3, 3]) * 1e3 < 1.0


def test_a_wrong_mount_shows_in_the_residual(pairs):
    flanges, boards = pairs
    good = solve_hand_eye(flanges, boards, methods=["park"])
    # Flange poses from a kinematic model 5 mm off along one axis at every pose.
    shifted = [
        f @ transform(axis_angle([1, 0, 0], np.radians(3.0) * k), (0.0, 0.0, 0.0))
        for k, f in enumerate(flanges)
    ]
    bad = solve_hand_eye(shifted, boards, methods=["park"])
    assert bad.residual_mm > 10 * good.residual_mm


def test_pairs_turning_about_one_axis_are_refused(pairs):
    flanges, boards = pairs
    spin = [flanges[0] @ transform(axis_angle([0, 0, 1], 0.2 * k)) for k in range(5)]
    with pytest.raises(HandEyeFailed, match="one axis"):
        solve_hand_eye(spin, boards[:5])
    with pytest.raises(HandEyeFailed, match="at least 3"):
        solve_hand_eye(flanges[:2], boards[:2])
    with pytest.raises(ValueError, match="one of each"):
        solve_hand_eye(flanges, boards[:-1])
    with pytest.raises(ValueError, match="methods"):
        solve_hand_eye(flanges, boards, methods=["magic"])
