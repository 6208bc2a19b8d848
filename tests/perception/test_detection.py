"""Detector backends and corner refinement against rendered ground truth."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from pbd.geometry import axis_angle, transform
from pbd.perception import (
    AprilTagDetector,
    ArucoTagDetector,
    CameraModel,
    SimCamera,
    SimScene,
    TagFace,
    make_detector,
)
from pbd.perception.refine import refine_corners
from pbd.perception.sim_camera import tag_corners

from .scenes import TAG


def random_views(camera: CameraModel, n: int, seed: int, blur: float = 0.0, noise: float = 0.0):
    """(image, true corners) of one tag at random distance, tilt and spin."""
    rng = np.random.default_rng(seed)
    sim = SimCamera(camera, tag_supersample_px=768, blur_sigma_px=blur, noise_sigma=noise, rng=rng)
    for _ in range(n):
        rot = axis_angle([0, 0, 1], rng.uniform(-np.pi, np.pi)) @ axis_angle(
            rng.normal(size=3), rng.uniform(0.0, 0.6)
        )
        pose = transform(
            rot, [rng.uniform(-0.04, 0.04), rng.uniform(-0.04, 0.04), rng.uniform(0.2, 0.8)]
        ) @ transform(axis_angle([1, 0, 0], np.pi))
        tag = TagFace(int(rng.integers(0, 587)), TAG, pose)
        img = sim.render(SimScene(tags=[tag]), np.eye(4))
        truth = camera.project(tag_corners(tag) @ pose[:3, :3].T + pose[:3, 3])
        yield img, tag.tag_id, truth


def errors(detector, camera, n=12, seed=1, refine=False, **deg):
    out = []
    for img, tag_id, truth in random_views(camera, n, seed, **deg):
        dets = detector.detect(img)
        assert [d.tag_id for d in dets] == [tag_id]
        corners = dets[0].corners
        if refine:
            [corners], [status] = refine_corners(img, [corners], [8])
            assert status == "refined"
        out.append(corners - truth)
    return np.concatenate(out)


def test_pupil_corners_are_corrected_to_the_opencv_pixel_centre(camera):
    err = errors(AprilTagDetector(), camera)
    assert np.abs(err.mean(axis=0)).max() < 0.03  # the raw backend is off by +0.5 px
    assert np.sqrt((err**2).sum(axis=1).mean()) < 0.15
    assert np.abs(err).max() < 0.5  # also proves the corner order TL, TR, BR, BL


def test_aruco_backend_with_subpixel_refinement_agrees(camera):
    err = errors(ArucoTagDetector(), camera)
    assert np.abs(err.mean(axis=0)).max() < 0.05
    assert np.abs(err).max() < 1.0


def test_edge_refinement_beats_the_backend_corners(camera):
    raw = errors(AprilTagDetector(), camera, n=10, seed=4)
    fine = errors(AprilTagDetector(), camera, n=10, seed=4, refine=True)
    rms_raw = np.sqrt((raw**2).sum(axis=1).mean())
    rms_fine = np.sqrt((fine**2).sum(axis=1).mean())
    assert rms_fine < 0.03
    assert rms_fine < rms_raw / 2


def test_edge_refinement_stays_unbiased_on_blurred_noisy_images(camera):
    fine = errors(AprilTagDetector(), camera, n=10, seed=5, refine=True, blur=1.0, noise=2.0)
    assert np.abs(fine.mean(axis=0)).max() < 0.03
    assert np.sqrt((fine**2).sum(axis=1).mean()) < 0.1


def test_refinement_keeps_corners_it_cannot_improve(camera):
    flat = np.full((480, 640), 128, np.uint8)
    quad = np.array([[100.0, 100.0], [140.0, 100.0], [140.0, 140.0], [100.0, 140.0]])
    [corners], [status] = refine_corners(flat, [quad], [8])
    assert corners == pytest.approx(quad) and status == "refused"  # no edge where claimed
    tiny = quad / 10.0 + 300.0  # 4 px tag: cells under a pixel
    [corners], [status] = refine_corners(flat, [tiny], [8])
    assert corners == pytest.approx(tiny) and status == "too_small"
    assert refine_corners(flat, [], []) == ([], [])
    with pytest.raises(ValueError, match="8-bit grey image"):
        refine_corners(flat.astype(np.uint16), [quad], [8])


def test_no_false_ids_on_clutter_and_noise(camera):
    rng = np.random.default_rng(7)
    detector = AprilTagDetector()
    for _ in range(5):
        noise = rng.integers(0, 256, (480, 640), dtype=np.uint8)
        assert detector.detect(noise) == []
    # Blocky clutter: random black/white squares of tag-cell size.
    blocks = (rng.random((60, 80)) > 0.5).astype(np.uint8) * 255
    clutter = np.kron(blocks, np.ones((8, 8), np.uint8))
    assert detector.detect(clutter) == []


def test_other_families_are_configurable(camera):
    sim = SimCamera(camera)
    pose = transform(axis_angle([1, 0, 0], np.pi), (0.0, 0.0, 0.3))
    img = sim.render(SimScene(tags=[TagFace(3, TAG, pose, family="tag25h9")]), np.eye(4))
    assert AprilTagDetector().detect(img) == []
    det = make_detector("apriltag", ("tag25h9",)).detect(img)
    assert [(d.family, d.tag_id) for d in det] == [("tag25h9", 3)]
    with pytest.raises(ValueError):
        make_detector("yolo")
    with pytest.raises(ValueError):
        AprilTagDetector(("tag99h1",))


def test_colour_images_are_accepted_and_float_images_refused(camera):
    sim = SimCamera(camera)
    pose = transform(axis_angle([1, 0, 0], np.pi), (0.0, 0.0, 0.3))
    gray = sim.render(SimScene(tags=[TagFace(9, TAG, pose)]), np.eye(4))
    bgr = np.repeat(gray[..., None], 3, axis=2)
    assert [d.tag_id for d in AprilTagDetector().detect(bgr)] == [9]
    with pytest.raises(ValueError, match="8-bit"):
        AprilTagDetector().detect(gray.astype(np.float32))


def test_refinement_refuses_a_quad_off_by_two_pixels(camera):
    """A quad 2 px off its tag disagrees with the tag's own edges: flagged, not 'fixed'."""
    [(img, _tag_id, truth)] = list(random_views(camera, 1, seed=9))
    off = truth + np.array([2.0, -1.5])
    [corners], [status] = refine_corners(img, [off], [8])
    assert status == "refused" and corners == pytest.approx(off)
    [corners], [status] = refine_corners(img, [truth + 0.4], [8])
    assert status == "refined" and np.abs(corners - truth).max() < 0.05


def test_the_lean_detections_read_what_pupil_reports(camera):
    """The detector reads libapriltag's results itself (no copy of the frame, no Python
    object per tag): the same ids, hamming, margins and corners as pupil's ``detect``."""
    sim = SimCamera(camera, tag_supersample_px=768, noise_sigma=2.0, rng=np.random.default_rng(3))
    tags = [
        TagFace(
            i,
            TAG,
            transform(
                axis_angle([1, 0, 0], np.pi) @ axis_angle([0, 0, 1], i),
                ((i - 1.5) * 0.06, 0.01 * i, 0.35),
            ),
        )
        for i in range(4)
    ]
    img = sim.render(SimScene(tags=tags), np.eye(4))
    detector = AprilTagDetector()._detector
    lean = detector.detections(img)
    pupil = detector.detect(img)
    assert len(lean) == len(pupil) == 4
    for (family, tag_id, hamming, margin, corners), d in zip(lean, pupil, strict=True):
        assert (family, tag_id, hamming, margin) == (
            d.tag_family.decode(),
            d.tag_id,
            d.hamming,
            d.decision_margin,
        )
        assert np.array_equal(corners, d.corners)


def test_the_threshold_contrast_floor_reaches_the_library(camera):
    """``min_white_black_diff``: a region whose local contrast is under the floor is left
    out of the quad search, so a tag fainter than the floor is not found."""
    sim = SimCamera(camera, contrast=0.25)  # black and white ~60 grey levels apart
    pose = transform(axis_angle([1, 0, 0], np.pi), (0.0, 0.0, 0.3))
    img = sim.render(SimScene(tags=[TagFace(5, TAG, pose)]), np.eye(4))
    assert [d.tag_id for d in AprilTagDetector(min_white_black_diff=25).detect(img)] == [5]
    assert AprilTagDetector(min_white_black_diff=120).detect(img) == []
    with pytest.raises(ValueError, match="min_white_black_diff"):
        AprilTagDetector(min_white_black_diff=300)


def test_refinement_reads_pixels_through_a_response_curve(camera):
    """``response`` maps the pixels the fit reads: the same fit as on the mapped frame."""
    [(img, _tag_id, truth)] = list(random_views(camera, 1, seed=11, blur=0.8))
    curve = np.clip(np.rint(255.0 * (np.arange(256) / 255.0) ** 2.2), 0, 255).astype(np.uint8)
    quads = [truth + 0.3]
    mapped = refine_corners(cv2.LUT(img, curve), quads, [8])
    read_through = refine_corners(img, quads, [8], response=curve)
    assert read_through[1] == mapped[1] == ["refined"]
    assert np.array_equal(read_through[0][0], mapped[0][0])
    with pytest.raises(ValueError, match="response"):
        refine_corners(img, quads, [8], response=curve.astype(float))
