"""Standing objects rest on something: the table or a known object's top face."""

from __future__ import annotations

import numpy as np

from pbd.geometry import axis_angle, transform
from pbd.perception import CameraModel
from pbd.perception.pose import refine_object_poses, square_points
from pbd.perception.resting import REST_GATE_M, resting_height

UP = np.array([0.0, 0.0, 1.0])
PLATE = (0.22, 0.10, 0.01)
TAG = 0.04


def at(x: float, y: float, z: float, yaw: float = 0.0) -> np.ndarray:
    return transform(axis_angle([0, 0, 1], yaw), (x, y, z))


def test_a_base_seen_near_the_table_rests_on_it():
    assert resting_height(at(0.4, 0.1, -0.0028), "tray#1", 0.0, {}, {}, UP) == 0.0


def test_a_base_seen_near_a_known_objects_top_rests_on_that_top():
    priors = {"plate#20": at(0.4, 0.18, 0.0, yaw=0.3)}
    sizes = {"plate#20": PLATE}
    seen = at(0.43, 0.19, 0.0122)  # over the plate's footprint, 2.2 mm above its top
    assert np.isclose(resting_height(seen, "tray#1", 0.0, priors, sizes, UP), 0.01)


def test_a_known_object_beside_the_base_is_no_support():
    priors, sizes = {"plate#20": at(0.4, 0.18, 0.0)}, {"plate#20": PLATE}
    assert resting_height(at(0.4, 0.30, 0.011), "tray#1", 0.0, priors, sizes, UP) is None


def test_an_object_in_the_air_or_on_something_unseen_rests_on_nothing():
    assert resting_height(at(0.4, 0.1, REST_GATE_M + 0.001), "tray#1", 0.0, {}, {}, UP) is None
    assert resting_height(at(0.4, 0.1, 0.2), "tray#1", 0.0, {}, {}, UP) is None


def test_an_object_is_not_its_own_support():
    priors, sizes = {"tray#1": at(0.4, 0.1, 0.0)}, {"tray#1": (0.12, 0.06, 0.025)}
    assert resting_height(at(0.4, 0.1, 0.026), "tray#1", 0.0, priors, sizes, UP) is None


def test_a_level_fixes_the_height_a_far_tag_off_the_centre_measures_worst():
    """The stack plate's 40 mm tag sits 85 mm from its centre; seen from 0.72 m with
    corners that read 1.5° of tilt, the plate's centre lands millimetres off in height
    (the wafer task's failure at shop-floor, seed 12). Held to its known level (within
    the arm's calibration, 1 mm) it lands less than half as far off, and no farther off
    in all."""
    camera = CameraModel.ideal(640, 480, np.radians(60.0))
    truth = transform(axis_angle([1, 0, 0], np.pi), (0.05, -0.05, 0.72))  # cam_T_object
    up_cam = truth[:3, 2]
    object_T_tag = transform(None, (0.085, 0.0, 0.01))
    points = square_points(TAG) + object_T_tag[:3, 3]
    tag = truth @ object_T_tag
    tilted = tag @ transform(axis_angle([0, 1, 0], np.radians(1.5))) @ np.linalg.inv(object_T_tag)
    pixels = camera.project(points @ tilted[:3, :3].T + tilted[:3, 3])
    level = float(up_cam @ truth[:3, 3])
    (free, _), (held, _) = (  # the level's effect, at the upright prior of that seed's run
        refine_object_poses(
            [truth], [points], [pixels], camera, up_cam=up_cam, levels=levels, sigma_up_rad=0.005
        )[0]
        for levels in (None, [level])
    )
    height_error = abs(float(up_cam @ (free[:3, 3] - truth[:3, 3])))
    assert height_error > 0.001
    assert abs(float(up_cam @ (held[:3, 3] - truth[:3, 3]))) < 0.5 * height_error
    assert np.linalg.norm(held[:3, 3] - truth[:3, 3]) <= np.linalg.norm(free[:3, 3] - truth[:3, 3])
