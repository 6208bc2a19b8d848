"""The camera image model: each effect does what it says, in the physical order."""

from __future__ import annotations

import numpy as np
import pytest

from pbd.geometry import axis_angle, transform
from pbd.perception import SimCamera, SimScene, TagFace
from pbd.perception.image_model import (
    CAMERA_LIKE,
    ImageModel,
    compress,
    motion_poses,
    pillbox,
)

from .scenes import TAG

FACING = transform(axis_angle([1, 0, 0], np.pi), (0.0, 0.0, 0.4))


def flat(value: float, shape=(120, 160)) -> np.ndarray:
    return np.full(shape, value, np.float32)


def test_the_default_model_is_the_identity_on_rendered_levels(camera, sim, two_boxes):
    from .scenes import look_down

    pose = look_down(0.0, 0.0, 0.5)
    plain = sim.render(two_boxes, pose)
    modelled = SimCamera(camera, tag_supersample_px=768, image_model=ImageModel()).render(
        two_boxes, pose
    )
    assert np.array_equal(plain, modelled)


def test_shot_noise_grows_with_the_signal_and_read_noise_does_not():
    rng = np.random.default_rng(0)
    shot = ImageModel(full_well=1000.0)
    dark, bright = (shot.apply(flat(v), rng).astype(float).var() for v in (40.0, 160.0))
    # variance = signal * 255 / full_well: 10.2 and 40.8 grey levels²
    assert dark == pytest.approx(40.0 * 0.255, rel=0.15)
    assert bright == pytest.approx(160.0 * 0.255, rel=0.15)
    read = ImageModel(read_noise=4.0)
    assert read.apply(flat(40.0), rng).astype(float).var() == pytest.approx(16.0, rel=0.15)
    assert read.apply(flat(160.0), rng).astype(float).var() == pytest.approx(16.0, rel=0.15)


def test_vignetting_darkens_the_corners_by_the_stated_fraction():
    out = ImageModel(vignetting=0.3).optics(flat(200.0, (101, 201)))
    assert out[50, 100] == pytest.approx(200.0, abs=0.5)
    for corner in (out[0, 0], out[0, -1], out[-1, 0], out[-1, -1]):
        assert corner == pytest.approx(140.0, abs=0.5)


def test_gamma_and_exposure_map_levels_as_a_camera_curve():
    rng = np.random.default_rng(0)
    out = ImageModel(gamma=2.2, exposure=0.5).apply(flat(200.0), rng)
    assert out[0, 0] == round(255 * (100 / 255) ** (1 / 2.2))
    assert ImageModel(exposure=2.0).apply(flat(200.0), rng)[0, 0] == 255  # clipped


def test_defocus_is_a_normalised_disc_that_spreads_an_edge():
    k = pillbox(2.0)
    assert k.sum() == pytest.approx(1.0)
    assert k[2, 2] > 0 and k[0, 0] == 0.0  # round, not square
    step = np.zeros((40, 40), np.float32)
    step[:, 20:] = 200.0
    out = ImageModel(defocus_px=2.0).optics(step)[20]
    assert out[17] == pytest.approx(0.0, abs=1e-3) and out[23] == pytest.approx(200.0)
    assert 0.0 < out[19] < out[20] < 200.0


def test_compression_round_trips_change_pixels_a_little():
    rng = np.random.default_rng(1)
    img = np.clip(rng.normal(120, 30, (96, 128)), 0, 255).astype(np.uint8)
    img[30:60, 40:90] = 20
    for codec in ("jpeg", "mpeg4"):
        out = compress(img, codec, 80)
        assert out.shape == img.shape and out.dtype == np.uint8
        assert not np.array_equal(out, img)
        assert np.abs(out.astype(int) - img)[35:55, 45:85].mean() < 12.0  # the block survives
    assert compress(img, "none") is img


def test_bad_parameters_are_refused_with_their_name():
    for kwargs, word in (
        ({"compression": "webp"}, "compression"),
        ({"gamma": 0.0}, "gamma"),
        ({"vignetting": 1.0}, "vignetting"),
        ({"read_noise": -1.0}, "read_noise"),
        ({"quality": 101}, "quality"),
    ):
        with pytest.raises(ValueError, match=word):
            ImageModel(**kwargs)


def test_motion_poses_span_the_exposure_symmetrically():
    poses = motion_poses(np.eye(4), np.array([0.1, 0, 0, 0, 0, 0.5]), 0.01, 500.0)
    assert len(poses) >= 3
    assert poses[0][0, 3] == pytest.approx(-0.0005) and poses[-1][0, 3] == pytest.approx(0.0005)
    mid = poses[len(poses) // 2] if len(poses) % 2 else None
    if mid is not None:
        assert np.allclose(mid, np.eye(4))


def test_motion_blur_smears_along_the_motion_and_keeps_the_tag_centred(camera):
    scene = SimScene(tags=[TagFace(5, TAG, FACING)])
    model = ImageModel(exposure_s=0.02)
    sim = SimCamera(camera, tag_supersample_px=768, image_model=model)
    still = sim.render(scene, np.eye(4)).astype(float)
    moving = sim.render(scene, np.eye(4), twist=np.array([0.2, 0, 0, 0, 0, 0])).astype(float)
    # 0.2 m/s for 20 ms at 0.4 m: ~5.5 px of smear along x, none along y.
    gx = np.abs(np.diff(moving, axis=1)).max() / np.abs(np.diff(still, axis=1)).max()
    gy = np.abs(np.diff(moving, axis=0)).max() / np.abs(np.diff(still, axis=0)).max()
    assert gx < 0.5 and gy > 0.8

    def dark_centroid(img):
        ys, xs = np.nonzero(img < 100)
        return xs.mean(), ys.mean()

    assert np.allclose(dark_centroid(moving), dark_centroid(still), atol=0.3)
    # Without a shutter time the twist changes nothing.
    assert np.array_equal(
        SimCamera(camera, tag_supersample_px=768, image_model=ImageModel()).render(
            scene, np.eye(4), twist=np.ones(6)
        ),
        still.astype(np.uint8),
    )


def test_camera_like_frames_are_still_readable(camera):
    scene = SimScene(tags=[TagFace(7, TAG, FACING)])
    img = SimCamera(camera, image_model=CAMERA_LIKE, rng=np.random.default_rng(2)).render(
        scene, np.eye(4), twist=np.array([0.02, 0.0, 0.0, 0.0, 0.05, 0.0])
    )
    from pbd.perception import AprilTagDetector

    assert [d.tag_id for d in AprilTagDetector().detect(img)] == [7]
