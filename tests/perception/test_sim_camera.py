"""Simulated camera: exact coverage, pixel-centre convention, degradations, occlusion."""

from __future__ import annotations

import numpy as np
import pytest

from pbd.geometry import axis_angle, transform
from pbd.perception import CameraModel, SimCamera, SimScene, SimTable, TagFace
from pbd.perception.sim_camera import tag_texture

from .scenes import TAG, box, look_down


def facing(distance: float, x: float = 0.0, y: float = 0.0):
    """camera_T_tag of a tag facing the camera (its z towards the lens)."""
    return transform(axis_angle([1.0, 0.0, 0.0], np.pi), (x, y, distance))


def test_tag_bitmap_is_36h11_with_black_border_and_white_ring():
    tex = tag_texture("tag36h11", 7)
    assert tex.shape == (10, 10)
    assert (tex[0] == 255).all() and (tex[:, -1] == 255).all()
    assert (tex[1, 1:9] == 0).all() and (tex[1:9, 1] == 0).all()
    with pytest.raises(ValueError):
        tag_texture("tag36h11", 100000)
    with pytest.raises(ValueError):
        tag_texture("tag99h1", 0)


def test_dark_area_equals_the_projected_area_of_the_black_cells(camera):
    """Anti-aliasing by exact coverage: grey levels integrate to the true area."""
    sim = SimCamera(camera, black=0.0, white=200.0, background=200.0, tag_supersample_px=1024)
    pose = facing(0.31, 0.013, -0.007)
    img = sim.render(SimScene(tags=[TagFace(5, TAG, pose)]), np.eye(4)).astype(float)
    dark_px = ((200.0 - img) / 200.0).sum()
    cell_px = camera.fx * (TAG / 8) / 0.31
    black_cells = int((tag_texture("tag36h11", 5) == 0).sum())
    assert dark_px == pytest.approx(black_cells * cell_px**2, rel=2e-3)


def test_pixel_centre_convention_centres_a_symmetric_tag(camera):
    """A tag on the optical axis is centred on (cx, cy) = (319.5, 239.5), not on (320, 240)."""
    sim = SimCamera(camera, black=0.0, white=255.0, background=255.0)
    img = sim.render(SimScene(tags=[TagFace(0, TAG, facing(0.3))]), np.eye(4)).astype(float)
    dark = 255.0 - img
    xs = np.arange(640.0)[None, :].repeat(480, axis=0)
    # The outer black border is symmetric; compare the centroid of the black square's
    # bounding rows/columns (where the border is) rather than of the coded interior.
    cols = np.flatnonzero(dark.sum(axis=0) > 0.5 * dark.sum(axis=0).max())
    rows = np.flatnonzero(dark.sum(axis=1) > 0.5 * dark.sum(axis=1).max())
    assert (cols[0] + cols[-1]) / 2 == pytest.approx(319.5, abs=0.51)
    assert (rows[0] + rows[-1]) / 2 == pytest.approx(239.5, abs=0.51)
    border_row = dark[rows[0] + 1, cols[0] : cols[-1] + 1]
    weights = border_row / border_row.sum()
    assert (weights * xs[0, cols[0] : cols[-1] + 1]).sum() == pytest.approx(319.5, abs=0.05)


def test_render_is_deterministic_and_degradations_do_what_they_say(camera, two_boxes):
    pose = look_down(0.0, 0.0, 0.4)
    clean = SimCamera(camera).render(two_boxes, pose)
    assert clean.shape == (480, 640) and clean.dtype == np.uint8
    assert np.array_equal(clean, SimCamera(camera).render(two_boxes, pose))
    noisy = SimCamera(camera, noise_sigma=4.0, rng=np.random.default_rng(3)).render(two_boxes, pose)
    assert np.std(noisy.astype(float) - clean) == pytest.approx(4.0, rel=0.1)
    blurred = SimCamera(camera, blur_sigma_px=1.5).render(two_boxes, pose)
    assert (
        np.abs(np.diff(blurred.astype(float), axis=1)).max()
        < np.abs(np.diff(clean.astype(float), axis=1)).max() / 2
    )
    low = SimCamera(camera, contrast=0.3).render(two_boxes, pose)
    assert np.ptp(low) < 0.4 * np.ptp(clean)


def test_nearer_box_hides_what_is_behind_it(camera):
    far_tag = SimScene(table=SimTable(), objects=[box(1, 0.0, 0.0)])
    occluder = transform(None, (0.0, 0.0, 0.1))
    from pbd.perception import SimObject

    hidden = SimScene(
        table=SimTable(),
        objects=[box(1, 0.0, 0.0), SimObject((0.1, 0.1, 0.02), occluder, (), 90.0)],
    )
    pose = look_down(0.0, 0.0, 0.5)
    img_far = SimCamera(camera).render(far_tag, pose)
    img_hidden = SimCamera(camera).render(hidden, pose)
    centre = (slice(230, 250), slice(310, 330))
    assert img_far[centre].std() > 20  # the tag's pattern
    assert img_hidden[centre].std() < 2  # a flat box face


def test_back_facing_and_behind_camera_tags_are_not_drawn(camera):
    sim = SimCamera(camera)
    back = transform(None, (0.0, 0.0, 0.3))  # tag z points away from the camera
    behind = facing(-0.3)
    for pose in (back, behind):
        img = sim.render(SimScene(tags=[TagFace(0, TAG, pose)]), np.eye(4))
        assert (img == sim.background).all()


def test_distortion_is_rendered_where_the_model_projects(camera):
    from pbd.perception import AprilTagDetector
    from pbd.perception.sim_camera import tag_corners

    cam = CameraModel(640, 480, 520.0, 520.0, 322.0, 236.0, (-0.25, 0.08, 0.0, 0.0, 0.0))
    pose = facing(0.35, 0.12, 0.08)
    img = SimCamera(cam).render(SimScene(tags=[TagFace(4, TAG, pose)]), np.eye(4))
    det = AprilTagDetector().detect(img)
    assert [d.tag_id for d in det] == [4]
    truth = cam.project(tag_corners(TagFace(4, TAG)) @ pose[:3, :3].T + pose[:3, 3])
    assert np.abs(det[0].corners - truth).max() < 0.3
