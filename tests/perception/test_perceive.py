"""Perceive on rendered images at known poses: accuracy, fusion, ambiguity, ids, visibility."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pbd.geometry import axis_angle, invert, rotation_angle, transform
from pbd.perception import (
    AprilTagDetector,
    Perceiver,
    SceneMemory,
    SimCamera,
    SimObject,
    SimScene,
    SimTable,
    TagFace,
    TagMount,
    TagTable,
    expected_visible,
    perceive,
)
from pbd.perception.pose import choose_candidate, square_points, tag_candidates

from .scenes import BOX, TAG, TOP, box, look_down, mount


@pytest.fixture
def table() -> TagTable:
    return TagTable([mount(1, "tray#1"), mount(2, "tray#2")])


def test_object_poses_are_sub_millimetre_at_half_a_metre(camera, sim, two_boxes, table):
    perceiver = Perceiver(camera, table)
    rng = np.random.default_rng(11)
    for _ in range(4):
        pose = look_down(
            rng.uniform(-0.02, 0.02),
            rng.uniform(-0.02, 0.02),
            0.5,
            rng.normal(size=3),
            rng.uniform(0.0, 0.25),
        )
        result = perceiver.perceive(sim.render(two_boxes, pose), pose, stamp=3.0)
        got = {o.instance_id: o for o in result.observations}
        assert sorted(got) == ["tray#1", "tray#2"]
        for obj, name in zip(two_boxes.objects, ("tray#1", "tray#2"), strict=True):
            o = got[name]
            assert o.object_type == "tray" and o.stamp == 3.0
            assert o.tag_ids == (int(name[-1]),)
            err_mm = np.linalg.norm((o.pose @ TOP)[:3, 3] - (obj.world_T_object @ TOP)[:3, 3])
            assert err_mm * 1e3 < 0.3
            assert np.degrees(rotation_angle(o.pose[:3, :3], obj.world_T_object[:3, :3])) < 0.5
            assert o.reprojection_error_px < 0.1


def test_tag_to_object_transform_and_multi_tag_fusion(camera, sim):
    """A box with tags on its top and on a side: one fused pose at the box's own frame."""
    side = transform(
        axis_angle([0, 1, 0], np.pi / 2) @ axis_angle([0, 0, 1], np.pi / 2),
        (BOX[0] / 2, 0.0, BOX[2] / 2),
    )
    obj = SimObject(
        BOX,
        transform(axis_angle([0, 0, 1], 0.4), (0.02, -0.01, 0.0)),
        [TagFace(5, TAG, TOP), TagFace(6, 0.02, side)],
    )
    scene = SimScene(table=SimTable(), objects=[obj])
    tags = TagTable(
        [TagMount(5, TAG, "cube#1", "cube", TOP), TagMount(6, 0.02, "cube#1", "cube", side)]
    )
    eye = np.array([0.24, 0.08, 0.24])
    pose = transform(_look_at(eye, obj.world_T_object[:3, 3] + [0, 0, 0.02]), eye)
    result = perceive(sim.render(scene, pose), camera, pose, tags)
    assert sorted(t.detection.tag_id for t in result.tags) == [5, 6]
    [o] = result.observations
    assert o.tag_ids == (5, 6)
    assert np.linalg.norm(o.pose[:3, 3] - obj.world_T_object[:3, 3]) < 3e-4
    assert rotation_angle(o.pose[:3, :3], obj.world_T_object[:3, :3]) < np.radians(0.3)


def _look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Optical-frame rotation (z forward, y down) looking from eye to target."""
    z = (target - eye) / np.linalg.norm(target - eye)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    return np.column_stack((x, np.cross(z, x), z))


def test_unknown_tags_are_reported_but_never_become_objects(camera, sim, table):
    scene = SimScene(table=SimTable(), objects=[box(1, -0.04, 0.0), box(77, 0.05, 0.0)])
    pose = look_down(0.0, 0.0, 0.4)
    result = Perceiver(camera, table).perceive(sim.render(scene, pose), pose)
    assert [o.instance_id for o in result.observations] == ["tray#1"]
    assert [(d.family, d.tag_id) for d in result.unknown] == [("tag36h11", 77)]
    assert sorted(d.tag_id for d in result.detections) == [1, 77]
    doc = json.loads(json.dumps(result.to_dict()))
    assert doc["objects"][0]["instance_id"] == "tray#1"
    q = doc["objects"][0]["world_T_object"]["orientation"]
    assert set(q) == {"x", "y", "z", "w"}
    assert doc["unknown_tags"] == [{"family": "tag36h11", "tag_id": 77}]
    assert set(doc["timings_ms"]) == {"detect", "refine", "pose"}
    assert all(ms > 0.0 for ms in doc["timings_ms"].values())


def test_empty_table_and_duplicate_mounts():
    with pytest.raises(ValueError, match="twice"):
        TagTable([mount(1, "a"), mount(1, "b")])
    with pytest.raises(ValueError, match="size"):
        TagTable([TagMount(1, 0.0, "a", "t")])


def _ambiguous_views(camera, n: int, seed: int):
    """Far, noisy, slightly oblique views of a tag on the table: the IPPE pair is close."""
    rng = np.random.default_rng(seed)
    sim = SimCamera(camera, noise_sigma=4.0, blur_sigma_px=0.8, rng=rng)
    for i in range(n):
        w_T_c = look_down(0.0, 0.0, 1.0, (np.cos(i), np.sin(i), 0.0), rng.uniform(0.1, 0.35))
        w_T_tag = transform(
            axis_angle([0, 0, 1], rng.uniform(-3, 3)),
            (rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), 0.0),
        )
        img = sim.render(SimScene(tags=[TagFace(1, TAG, w_T_tag)]), w_T_c)
        yield img, w_T_c, w_T_tag


def test_ambiguity_is_resolved_by_the_table_plane_and_the_prior(camera):
    perceiver = Perceiver(camera, TagTable([]))
    flips = {"reprojection only": 0, "table plane": 0, "prior": 0}
    ambiguous = 0
    for img, w_T_c, w_T_tag in _ambiguous_views(camera, 30, seed=3):
        [det] = perceiver.detector.detect(img)
        cands = tag_candidates(det.corners, TAG, camera)
        c_T_tag = invert(w_T_c) @ w_T_tag
        errs = [rotation_angle(c.cam_T_tag[:3, :3], c_T_tag[:3, :3]) for c in cands]
        if len(cands) < 2 or abs(errs[0] - errs[1]) < np.radians(5):
            continue
        ambiguous += 1
        right = int(np.argmin(errs))
        up_cam = invert(w_T_c)[:3, 2]
        picks = {
            "reprojection only": 0,
            "table plane": choose_candidate(cands, up_cam=up_cam, expected_up_cos=1.0)[0],
            "prior": choose_candidate(cands, prior_cam_T_tag=c_T_tag)[0],
        }
        for name, pick in picks.items():
            flips[name] += pick != right
    assert ambiguous >= 5  # the test does exercise the ambiguity
    assert flips["reprojection only"] >= 1
    assert flips["table plane"] == 0 and flips["prior"] == 0


def test_priors_flow_from_the_memory_into_perceive(camera, sim, two_boxes, table):
    memory = SceneMemory()
    perceiver = Perceiver(camera, table)
    pose = look_down(0.0, 0.0, 0.45)
    first = perceiver.perceive(sim.render(two_boxes, pose), pose, 1.0)
    memory.update(first.observations, 1.0)
    priors = {e.instance_id: e.pose for e in memory.instances()}
    second = perceiver.perceive(sim.render(two_boxes, pose), pose, 2.0, priors=priors)
    # The first look reads its tags through a coarser pass and candidate windows, so its
    # refit starts from other quads: the poses agree to the refit's convergence.
    for a, b in zip(first.observations, second.observations, strict=True):
        assert b.pose[:3, 3] == pytest.approx(a.pose[:3, 3], abs=5e-5)
        assert np.degrees(rotation_angle(a.pose[:3, :3], b.pose[:3, :3])) < 0.05


def test_expected_visible_follows_the_camera(camera, sim, two_boxes, table):
    memory = SceneMemory()
    pose = look_down(0.0, 0.0, 0.45)
    memory.update(
        Perceiver(camera, table).perceive(sim.render(two_boxes, pose), pose).observations, 0.0
    )
    assert expected_visible(camera, pose, table, memory.instances()) == ["tray#1", "tray#2"]
    away = look_down(1.0, 0.0, 0.45)
    assert expected_visible(camera, away, table, memory.instances()) == []
    too_far = look_down(0.0, 0.0, 5.0)
    assert expected_visible(camera, too_far, table, memory.instances()) == []


def test_tags_the_fast_pass_misses_are_found_again_around_their_prior(
    camera, sim, two_boxes, table
):
    # A fast pass that cannot see 36h11 at all stands in for one that missed a faint tag
    # (and no candidate search, which would find it without priors).
    blind = Perceiver(camera, table, AprilTagDetector(("tag16h5",)), candidate_search="never")
    pose = look_down(0.0, 0.0, 0.45)
    image = sim.render(two_boxes, pose)
    assert blind.perceive(image, pose).observations == []
    priors = {"tray#1": two_boxes.objects[0].world_T_object}
    result = blind.perceive(image, pose, priors=priors)
    [o] = result.observations
    assert o.instance_id == "tray#1"
    assert np.linalg.norm(o.pose[:3, 3] - priors["tray#1"][:3, 3]) < 3e-4
    no_redetect = Perceiver(
        camera, table, AprilTagDetector(("tag16h5",)), redetect=False, candidate_search="never"
    )
    assert no_redetect.perceive(image, pose, priors=priors).observations == []
    # Without priors the candidate search finds both, however blind both fast passes are.
    first_look = Perceiver(
        camera,
        table,
        AprilTagDetector(("tag16h5",)),
        first_look_detector=AprilTagDetector(("tag16h5",)),
    )
    assert [o.instance_id for o in first_look.perceive(image, pose).observations] == [
        "tray#1",
        "tray#2",
    ]


def test_the_table_plane_steadies_far_noisy_tags(camera):
    """Upright objects: the MAP fusion's tilt prior cuts the rotation noise of small tags."""
    upright = Perceiver(camera, TagTable([TagMount(1, TAG, "t#1", "t", upright=True)]))
    free = Perceiver(camera, TagTable([TagMount(1, TAG, "t#1", "t", upright=False)]))
    errs = {"upright": [], "free": []}
    for img, w_T_c, w_T_tag in _ambiguous_views(camera, 12, seed=8):
        for name, perceiver in (("upright", upright), ("free", free)):
            obs = perceiver.perceive(img, w_T_c).observations
            if obs:
                errs[name].append(rotation_angle(obs[0].pose[:3, :3], w_T_tag[:3, :3]))
    assert len(errs["upright"]) >= 10
    assert np.median(errs["upright"]) < np.median(errs["free"]) / 2
    assert np.degrees(np.max(errs["upright"])) < 10.0


def test_unsupported_decimation_is_refused():
    with pytest.raises(ValueError, match="quad_decimate"):
        AprilTagDetector(quad_decimate=1.25)


def test_a_tag_id_seen_twice_is_not_trusted(camera, sim, table):
    scene = SimScene(
        table=SimTable(), objects=[box(1, -0.05, 0.0), box(1, 0.05, 0.0), box(2, 0.0, 0.06)]
    )
    pose = look_down(0.0, 0.0, 0.45)
    result = Perceiver(camera, table).perceive(sim.render(scene, pose), pose)
    assert [o.instance_id for o in result.observations] == ["tray#2"]
    assert sorted(d.tag_id for d in result.detections) == [1, 1, 2]


def test_a_quad_its_pixels_refuse_is_detected_again_not_trusted(camera):
    """Far, blurred, faint tags: the fast pass sometimes lands ~2 px off (measured); those
    quads are found again at full resolution instead of yielding a pose centimetres off."""
    rng = np.random.default_rng(21)
    sim = SimCamera(camera, blur_sigma_px=1.0, noise_sigma=3.0, contrast=0.5, rng=rng)
    perceiver = Perceiver(camera, TagTable([mount(2, "tray#2")]))
    fast_off, errors = 0, []
    for _ in range(16):
        obj = box(2, rng.uniform(-0.1, 0.1), rng.uniform(-0.08, 0.08), rng.uniform(-3, 3))
        pose = look_down(0.0, 0.0, 1.03, (*rng.normal(size=2), 0.0), rng.uniform(0, 0.25))
        img = sim.render(SimScene(table=SimTable(), objects=[obj]), pose)
        c_T_tag = invert(pose) @ obj.world_T_object @ TOP
        truth = camera.project(square_points(TAG) @ c_T_tag[:3, :3].T + c_T_tag[:3, 3])
        fast = perceiver.detector.detect(img)
        if fast and np.abs(fast[0].corners - truth).max() > 1.0:
            fast_off += 1
        for o in perceiver.perceive(img, pose).observations:
            errors.append(np.linalg.norm(o.pose[:3, 3] - obj.world_T_object[:3, 3]))
    assert fast_off >= 1  # the situation does occur
    assert len(errors) >= 5 and max(errors) < 0.008


def test_the_contrast_floors_change_the_speed_not_what_is_found(camera):
    """The fast pass and the windows leave regions fainter than their floors (noise on
    flat ground) out of the quad search: on noisy, blurred, faint frames at 1 m they find
    the same tags, at the same corners, as with the library's own floor, with priors (the
    windows around predicted tags) and without (the first look's candidate windows)."""
    rng = np.random.default_rng(5)
    sim = SimCamera(camera, blur_sigma_px=1.0, noise_sigma=3.0, contrast=0.5, rng=rng)
    table = TagTable([mount(i, f"tray#{i}") for i in range(4)])
    floors = Perceiver(camera, table)
    library = Perceiver(
        camera,
        table,
        AprilTagDetector(quad_decimate=1.5, quad_sigma=0.8),
        roi_detector=AprilTagDetector(),
    )
    scene = SimScene(
        table=SimTable(),
        objects=[
            box(i, (i % 2 - 0.5) * 0.12, (i // 2 - 0.5) * 0.1, rng.uniform(-3, 3)) for i in range(4)
        ],
    )
    priors = {f"tray#{o.tags[0].tag_id}": o.world_T_object for o in scene.objects}
    found = 0
    for _ in range(6):
        pose = look_down(
            *rng.normal(0.0, 0.005, 2), 1.03, (*rng.normal(size=2), 0.0), rng.uniform(0.0, 0.2)
        )
        img = sim.render(scene, pose)
        for p in (priors, None):
            ours, theirs = (x.find_tags(img, pose, p) for x in (floors, library))
            assert [(d.tag_id, d.corners.tolist()) for d in ours] == [
                (d.tag_id, d.corners.tolist()) for d in theirs
            ]
            found += len(ours)
    assert found >= 40  # of 48
