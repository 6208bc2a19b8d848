"""A first look (no priors) on camera-like frames finds the small tags the fast pass
misses, and the edge refit stays unbiased on a gamma-encoded camera."""

from __future__ import annotations

import numpy as np
import pytest

from pbd.geometry import axis_angle, transform
from pbd.perception import (
    AprilTagDetector,
    Perceiver,
    SimCamera,
    SimScene,
    SimTable,
    TagFace,
    TagMount,
    TagTable,
)
from pbd.perception.detector import QuadCandidates
from pbd.perception.image_model import CAMERA_LIKE, CAMERA_LIKE_VIDEO, ImageModel
from pbd.perception.sim_camera import tag_corners

from .scenes import TAG, look_down, tag_grid

ALL_TAGS = TagTable([TagMount(i, TAG, f"tag#{i}", "tag") for i in range(587)])


class CountingCandidates(QuadCandidates):
    """The real candidate search, counting its calls."""

    calls = 0

    def find(self, gray):
        self.calls += 1
        return super().find(gray)


@pytest.mark.parametrize("model", [CAMERA_LIKE, CAMERA_LIKE_VIDEO], ids=["jpeg", "video"])
def test_first_look_finds_every_small_tag_on_camera_like_frames(camera, model):
    rng = np.random.default_rng(11)
    sim = SimCamera(camera, rng=rng, image_model=model)
    found_all = found_fast = visible = 0
    for side in (16, 20):
        tags = tag_grid(rng, side, camera.fx)
        img = sim.render(
            SimScene(table=SimTable(), tags=tags),
            look_down(0.0, 0.0, 0.6),
            twist=np.array([0.03, -0.02, 0.0, 0.05, 0.0, 0.05]),
        )
        ids = {t.tag_id for t in tags}
        full = {d.tag_id for d in Perceiver(camera, ALL_TAGS).find_tags(img)}
        fast = {
            d.tag_id for d in Perceiver(camera, ALL_TAGS, candidate_search="never").find_tags(img)
        }
        assert full <= ids and fast <= full  # no false ids, nothing lost by the rescue
        found_all, found_fast, visible = (
            found_all + len(full),
            found_fast + len(fast),
            visible + len(ids),
        )
    assert found_all == visible
    assert found_fast < 0.6 * visible  # what the fast pass alone sees


def test_candidate_search_runs_on_first_looks_only_by_default(camera, sim):
    tags = [TagFace(3, TAG, transform(None, (0.0, 0.0, 0.0)))]
    table = TagTable([TagMount(3, TAG, "t#3", "t")])
    scene = SimScene(table=SimTable(), tags=tags)
    pose = look_down(0.0, 0.0, 0.5)
    img = sim.render(scene, pose)
    counting = CountingCandidates()
    perceiver = Perceiver(camera, table, candidates=counting)
    first = perceiver.perceive(img, pose)
    assert counting.calls == 1 and [d.tag_id for d in first.detections] == [3]
    perceiver.perceive(img, pose, priors={"t#3": first.observations[0].pose})
    assert counting.calls == 1
    always = Perceiver(camera, table, candidates=counting, candidate_search="always")
    always.perceive(img, pose, priors={"t#3": first.observations[0].pose})
    assert counting.calls == 2
    with pytest.raises(ValueError, match="candidate_search"):
        Perceiver(camera, table, candidate_search="sometimes")


def test_no_false_ids_from_candidate_windows_on_clutter(camera):
    rng = np.random.default_rng(4)
    img = np.clip(rng.normal(110, 25, (camera.height, camera.width)), 0, 255).astype(np.uint8)
    for _ in range(60):  # dark and light rectangles: quads to propose, nothing to decode
        x, y = rng.integers(0, camera.width - 40), rng.integers(0, camera.height - 40)
        w, h = rng.integers(8, 40, 2)
        img[y : y + h, x : x + w] = rng.choice([20, 230])
    assert Perceiver(camera, ALL_TAGS).find_tags(img) == []


def radial_offsets(camera, model: ImageModel, response_gamma: float, n: int = 10) -> np.ndarray:
    """Mean outward offset of the refitted corners from the truth, per tag."""
    rng = np.random.default_rng(8)
    sim = SimCamera(camera, tag_supersample_px=768, rng=rng, image_model=model)
    perceiver = Perceiver(
        camera, TagTable([TagMount(2, TAG, "t#2", "t")]), response_gamma=response_gamma
    )
    out = []
    for _ in range(n):
        rot = axis_angle([0, 0, 1], rng.uniform(-np.pi, np.pi)) @ axis_angle(
            rng.normal(size=3), rng.uniform(0.0, 0.5)
        )
        pose = transform(
            rot, [rng.uniform(-0.03, 0.03), rng.uniform(-0.03, 0.03), rng.uniform(0.25, 0.6)]
        ) @ transform(axis_angle([1, 0, 0], np.pi))
        tag = TagFace(2, TAG, pose)
        img = sim.render(SimScene(tags=[tag]), np.eye(4))
        truth = camera.project(tag_corners(tag) @ pose[:3, :3].T + pose[:3, 3])
        [det] = perceiver.find_tags(img)
        outward = truth - truth.mean(axis=0)
        outward /= np.linalg.norm(outward, axis=1, keepdims=True)
        out.append(((det.corners - truth) * outward).sum(axis=1).mean())
    return np.array(out)


def test_refit_on_a_gamma_camera_is_unbiased_once_linearised(camera):
    model = ImageModel(gamma=2.2, exposure=0.8, defocus_px=0.7)
    assert radial_offsets(camera, model, 1.0).mean() < -0.1  # the tag looks too small
    assert abs(radial_offsets(camera, model, 2.2).mean()) < 0.03


def test_half_pixel_correction_holds_under_camera_effects(camera):
    rng = np.random.default_rng(9)
    sim = SimCamera(camera, tag_supersample_px=768, rng=rng, image_model=CAMERA_LIKE)
    errs = []
    for k in range(10):
        pose = transform(
            axis_angle([0, 0, 1], 0.4 * k), (0.01 * k - 0.05, 0.0, 0.35 + 0.02 * k)
        ) @ transform(axis_angle([1, 0, 0], np.pi))
        tag = TagFace(k, TAG, pose)
        img = sim.render(SimScene(tags=[tag]), np.eye(4))
        truth = camera.project(tag_corners(tag) @ pose[:3, :3].T + pose[:3, 3])
        [det] = AprilTagDetector().detect(img)
        errs.append(det.corners - truth)
    assert np.abs(np.concatenate(errs).mean(axis=0)).max() < 0.05
