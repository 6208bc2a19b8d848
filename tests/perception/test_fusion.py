"""The fusion solve on exact corners: it must land on the truth, not just lower its cost."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from pbd.geometry import axis_angle, rotation_angle, transform
from pbd.perception import CameraModel, Perceiver, TagMount, TagTable
from pbd.perception import pose as pose_module
from pbd.perception import refine as refine_module
from pbd.perception.pose import (
    SIGMA_CORNER_PX,
    SIGMA_UPRIGHT_RAD,
    refine_object_poses,
    square_points,
)
from pbd.perception.warmup import warm_up
from pbd.spd import solve_spd

from .scenes import TOP, look_down

TAG = 0.04


def tilted_box(rng: np.random.Generator, depth: float) -> np.ndarray:
    """A camera-frame object pose seen from above at ``depth``, its z axis towards the camera."""
    rot = axis_angle(rng.normal(size=3), rng.uniform(0.0, 0.4)) @ axis_angle([1, 0, 0], np.pi)
    return transform(rot, (rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), depth))


def corners(camera: CameraModel, cam_T_object: np.ndarray, object_points: np.ndarray):
    return camera.project(object_points @ cam_T_object[:3, :3].T + cam_T_object[:3, 3])


def perturbed(rng: np.random.Generator, pose: np.ndarray) -> np.ndarray:
    """The pose moved by ~3 mm and ~2°: a seed as far off as a poor IPPE solution."""
    return (
        transform(axis_angle(rng.normal(size=3), np.radians(2.0)), rng.normal(0.0, 0.003, 3)) @ pose
    )


@pytest.mark.parametrize("distortion", [(), (-0.28, 0.07, 0.001, -0.0005, 0.0)])
def test_fusion_converges_to_the_true_poses_of_every_object(distortion):
    camera = CameraModel.ideal(640, 480, np.radians(60.0), distortion=distortion)
    rng = np.random.default_rng(3)
    truths = [tilted_box(rng, depth) for depth in (0.3, 0.5, 0.8)]
    # One object with two tags on different faces, two with one tag each.
    side = transform(axis_angle([0, 1, 0], np.pi / 2), (0.025, 0.0, -0.015))
    two_tags = np.vstack((square_points(TAG), square_points(0.02) @ side[:3, :3].T + side[:3, 3]))
    points = [two_tags, square_points(TAG), square_points(TAG)]
    pixels = [corners(camera, t, p) for t, p in zip(truths, points, strict=True)]
    seeds = [perturbed(rng, t) for t in truths]
    fused = refine_object_poses(seeds, points, pixels, camera)
    for (pose, rms), truth in zip(fused, truths, strict=True):
        assert np.linalg.norm(pose[:3, 3] - truth[:3, 3]) < 1e-7
        assert rotation_angle(pose[:3, :3], truth[:3, :3]) < 1e-6
        assert rms < 1e-4


def map_cost(camera, pose, points, pixels, up_cam):
    """The fusion's documented cost, computed independently of the solver."""
    reprojection = (corners(camera, pose, points) - pixels) / SIGMA_CORNER_PX
    tilt = np.cross(pose[:3, 2], up_cam) / SIGMA_UPRIGHT_RAD
    return float((reprojection**2).sum() + (tilt**2).sum())


def test_the_table_prior_balances_pixels_and_level_at_its_minimum():
    """A far tag whose corners say 3° of tilt on a level table: the fused pose is a true
    minimum of pixels + prior (no nudge of rotation or position lowers it), and it sits
    between the two, nearer level than the pixels."""
    camera = CameraModel.ideal(640, 480, np.radians(60.0))
    level = transform(axis_angle([1, 0, 0], np.pi), (0.01, -0.02, 0.9))
    up_cam = level[:3, 2]  # the object's z axis in the camera frame is world up
    tilted = transform(axis_angle([1, 0, 0], np.radians(3.0))) @ level
    points = square_points(TAG)
    pixels = corners(camera, tilted, points)
    [(fused, _)] = refine_object_poses([level], [points], [pixels], camera, up_cam=up_cam)
    best = map_cost(camera, fused, points, pixels, up_cam)
    for axis in np.eye(3):
        for sign in (-1.0, 1.0):
            turned = transform(axis_angle(axis, sign * 1e-5)) @ fused
            moved = transform(None, sign * 1e-6 * axis) @ fused
            assert best <= map_cost(camera, turned, points, pixels, up_cam)
            assert best <= map_cost(camera, moved, points, pixels, up_cam)
    tilt = np.degrees(np.arccos(np.clip(fused[:3, 2] @ up_cam, -1.0, 1.0)))
    assert 0.0 < tilt < 1.5


def test_the_table_prior_applies_to_upright_objects_only():
    camera = CameraModel.ideal(640, 480, np.radians(60.0))
    level = transform(axis_angle([1, 0, 0], np.pi), (0.0, 0.0, 0.9))
    tilted = transform(axis_angle([1, 0, 0], np.radians(3.0))) @ level
    pixels = corners(camera, tilted, square_points(TAG))
    (with_prior, _), (without, rms) = refine_object_poses(
        [level, level],
        [square_points(TAG)] * 2,
        [pixels] * 2,
        camera,
        up_cam=level[:3, 2],
        upright=[True, False],
    )
    assert np.degrees(rotation_angle(without[:3, :3], tilted[:3, :3])) < 1e-4 and rms < 1e-4
    assert np.degrees(rotation_angle(with_prior[:3, :3], tilted[:3, :3])) > 1.0


def test_fusion_of_nothing_is_nothing():
    assert refine_object_poses([], [], [], CameraModel.ideal(64, 48, 1.0)) == []


def test_spd_solve_matches_numpy_and_refuses_an_indefinite_matrix():
    rng = np.random.default_rng(0)
    for n in (5, 6):
        a = rng.normal(size=(n, n))
        a = a @ a.T + 0.1 * np.eye(n)
        b = rng.normal(size=n)
        np.testing.assert_allclose(solve_spd(a, b), np.linalg.solve(a, b), rtol=1e-10)
    assert np.isnan(solve_spd(np.diag([1.0, -1.0, 1.0]), np.ones(3))).all()


def entry_kernels():
    """The compiled entry points (the kernels they call are compiled into them)."""
    return {"refit": refine_module._refine_quads, "fusion": pose_module._fuse}


def test_warm_up_compiles_what_a_real_frame_needs(camera, sim, two_boxes):
    """After warm_up, perceiving a rendered frame compiles nothing more (a kernel called
    with another array layout or dtype than the warm-up's would compile again, mid-run)."""
    warm_up()
    compiled = {name: len(f.signatures) for name, f in entry_kernels().items()}
    assert compiled == {"refit": 1, "fusion": 1}
    table = TagTable([TagMount(i, TAG, f"tray#{i}", "tray", TOP) for i in (1, 2)])
    cam_pose = look_down(0.01, 0.0, 0.5)
    result = Perceiver(camera, table).perceive(sim.render(two_boxes, cam_pose), cam_pose)
    assert len(result.observations) == 2
    assert {name: len(f.signatures) for name, f in entry_kernels().items()} == compiled


def test_warm_up_as_a_command_says_when_the_kernels_are_ready():
    done = subprocess.run(
        [sys.executable, "-m", "pbd.perception.warmup"],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    assert done.stdout.startswith("perception kernels ready (")
