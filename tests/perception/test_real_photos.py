"""The first look on real photographs (``tests/data/real-tags``): what the AprilTag library
finds at full resolution, pbd finds too (one tag of slack per set), with no false id, and
a small tag stays findable however large the frame it sits in."""

from pathlib import Path
from types import ModuleType

import pytest
from bench_script import load_benchmark

from pbd.perception import Perceiver, TagTable
from pbd.perception.detector import QuadCandidates

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def bench() -> ModuleType:
    return load_benchmark("perception_real")


@pytest.fixture(scope="module")
def sets(bench: ModuleType) -> dict:
    return bench.load_sets()


def first_look(photo) -> set[int]:
    return {d.tag_id for d in Perceiver(photo.camera, TagTable([])).find_tags(photo.gray)}


@pytest.mark.parametrize("name", ["road", "rotation"])
def test_the_first_look_finds_what_full_resolution_apriltag_finds(sets: dict, name: str) -> None:
    photos = sets[name]
    reference = sum(len(p.reference) for p in photos)
    assert reference >= {"road": 50, "rotation": 15}[name]  # the set's tags are all there
    found, false = 0, []
    for photo in photos:
        ids = first_look(photo)
        found += len(ids & photo.reference.keys())
        false += [(photo.name, i) for i in ids - photo.reference.keys()]
    assert found >= reference - 1, f"{name}: {found} of {reference}"
    assert not false


def test_small_tags_are_found_whatever_the_frame_size(sets: dict) -> None:
    """The downscaled road photographs alone and framed at 1920x1440: the same tags
    (aruco's perimeter floor was a fraction of the frame: 18 of 28 in the large frame)."""
    alone = [first_look(p) for p in sets["road@0.5"]]
    framed = [first_look(p) for p in sets["road@0.5_in_1920x1440"]]
    assert sum(map(len, alone)) >= 25
    assert framed == alone


def test_a_small_quad_is_a_candidate_in_a_large_frame(sets: dict) -> None:
    """A 12-16 px tag: its quad is proposed at 640 px and at 1920 px of frame alike."""
    small = sets["road@0.5"][0]
    framed = sets["road@0.5_in_1920x1440"][0]
    candidates = QuadCandidates()

    def quads(gray) -> int:
        decoded, rejected = candidates.find(gray)
        return len(decoded) + len(rejected)

    assert quads(framed.gray) >= quads(small.gray) > 0


def test_tags_seen_and_not_trusted_are_reported_with_why_and_drawn(sets: dict) -> None:
    """A real photograph at a third of its size: one tag decodes only with two bits
    corrected (pbd takes one), another's corners disagree with its edges."""
    import cv2
    import numpy as np

    from pbd.perception import CameraModel, TagMount
    from pbd.perception.overlay import REJECTED, draw_detections

    why = {}
    for name in ("test_image_multiple_02.png", "test_image_multiple_06.png"):
        photo = next(p for p in sets["road"] if p.name == name)
        gray = cv2.resize(photo.gray, None, fx=0.35, fy=0.35, interpolation=cv2.INTER_AREA)
        h, w = gray.shape
        mounts = [TagMount(i, 0.065, f"sign#{i}", "sign") for i in photo.reference]
        result = Perceiver(CameraModel(w, h, 120, 120, w / 2, h / 2), TagTable(mounts)).perceive(
            gray, np.eye(4)
        )
        why.update({d.tag_id: reason for d, reason in result.rejected})
        drawn = draw_detections(gray, result)
        red = np.all(drawn == np.array(REJECTED, np.uint8), axis=2).sum()
        assert red > 0
        assert all(t.detection.tag_id not in why for t in result.tags)
    assert why == {85: "2 bits corrected (at most 1)",
                   144: "its corners disagree with its edges (refit refused)"}  # fmt: skip
