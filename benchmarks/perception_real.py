"""Tag detection on real photographs: pbd's first look against the AprilTag library.

The images are camera photographs (``tests/data/real-tags``, see its NOTICE): a robot's
rectified camera looking at 65 mm tags on signs and boxes (``road``: 11 images, 6-127 px
tags) and one tag turned about its vertical axis in 10° steps (``rotation``: 15 images,
108-121 px). Small tags are what a cell's camera sees of a part's tag from a survey
pose, so every set is also measured downscaled (area-averaged, as a camera with fewer
pixels would see it) and JPEG-encoded at quality 80 (``road@0.5``: 3-64 px,
``rotation@0.25``: 27-30 px). ``--images DIR`` adds another folder of photographs laid
out the same way (a ``sets.json``).

What counts: a set's reference tags are those the AprilTag library finds at full
resolution on the original photograph with no bit corrected (the tags present); a
downscaled image keeps its original's reference, sizes scaled. A method's recall is the
share of reference tags it reports, binned by the tag's side in pixels (the square root
of its quad's area); a reported id that is not in the image's reference is a false id.
Time is wall time per image (median of ``--repeats`` runs per image, methods
interleaved image by image so that the machine's load falls on all alike).

On the rotation set the poses are checked against the stated geometry: the tag turns
about one axis by the stated angle, so each image's rotation relative to the 0° image
must be that angle (``turn_error_deg``), and the tag's centre stays put
(``centre_spread_mm``: distance from the set's median centre). pbd's pose is its
perceiver's (edge refit, IPPE); the library's its own (``estimate_tag_pose``).

    python benchmarks/perception_real.py --json    # or as the real-image section of perception.py
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pbd.geometry import rotation_angle
from pbd.perception import CameraModel, Perceiver, TagMount, TagTable
from pbd.perception.detector import AprilTagDetector, TagDetection
from pbd.perception.detector import _SafeDetector as SafeDetector

IMAGES = Path(__file__).resolve().parents[1] / "tests" / "data" / "real-tags"
# Downscaled variants: (scale, JPEG quality) per set.
DOWNSCALED = {"road": (0.5, 80), "rotation": (0.25, 80)}
# The downscaled road photographs framed in a larger image (edges replicated): the same
# tags in a high-resolution camera's frame, where detectors tuned in fractions of the
# frame lose small tags.
FRAMED = ("road", (1920, 1440))
SIZE_BINS_PX = (0.0, 16.0, 24.0, 32.0, 64.0, float("inf"))


@dataclass(frozen=True)
class Photo:
    """One photograph as a method sees it, with the tags known to be in it."""

    name: str
    gray: np.ndarray
    camera: CameraModel
    tag_size_m: float
    reference: dict[int, float]  # tag id -> side in pixels in this image
    turn_deg: float | None = None


def _side_px(corners: np.ndarray) -> float:
    """A tag's side in pixels: the square root of its quad's area."""
    return float(np.sqrt(abs(cv2.contourArea(np.asarray(corners, np.float32)))))


def _reference(gray: np.ndarray) -> dict[int, float]:
    """The tags in a photograph: the AprilTag library at full resolution, no bit corrected."""
    found = SafeDetector(families="tag36h11", quad_decimate=1.0).detections(gray)
    return {tag_id: _side_px(c) for _, tag_id, hamming, _, c in found if hamming == 0}


def _degrade(gray: np.ndarray, scale: float, quality: int) -> np.ndarray:
    small = cv2.resize(gray, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    ok, data = cv2.imencode(".jpg", small, [cv2.IMWRITE_JPEG_QUALITY, quality])
    assert ok
    return cv2.imdecode(data, cv2.IMREAD_GRAYSCALE)


def load_sets(folder: Path = IMAGES, downscaled: bool = True) -> dict[str, list[Photo]]:
    """Every set of ``folder``'s ``sets.json``, and (``downscaled``) its smaller variants."""
    manifest = json.loads((folder / "sets.json").read_text())
    sets: dict[str, list[Photo]] = {}
    for name, spec in manifest["sets"].items():
        originals = []
        for file, (fx, fy, cx, cy) in spec["images"].items():
            gray = cv2.imread(str(folder / file), cv2.IMREAD_GRAYSCALE)
            if gray is None:
                raise FileNotFoundError(f"{folder / file}: not a readable image")
            h, w = gray.shape
            photo = Photo(
                file,
                gray,
                CameraModel(w, h, fx, fy, cx, cy),
                spec["tag_size_m"],
                _reference(gray),
                spec.get("turn_deg", {}).get(file),
            )
            originals.append(photo)
        sets[name] = originals
        if downscaled and name in DOWNSCALED:
            scale, quality = DOWNSCALED[name]
            sets[f"{name}@{scale:g}"] = [
                Photo(
                    p.name,
                    _degrade(p.gray, scale, quality),
                    _scaled_camera(p.camera, scale),
                    p.tag_size_m,
                    {i: side * scale for i, side in p.reference.items()},
                )
                for p in originals
            ]
    if downscaled and FRAMED[0] in manifest["sets"]:
        name = f"{FRAMED[0]}@{DOWNSCALED[FRAMED[0]][0]:g}"
        width, height = FRAMED[1]
        sets[f"{name}_in_{width}x{height}"] = [_framed(p, width, height) for p in sets[name]]
    return sets


def _framed(photo: Photo, width: int, height: int) -> Photo:
    """``photo`` in the middle of a ``width`` x ``height`` frame, its edges replicated."""
    h, w = photo.gray.shape
    top, left = (height - h) // 2, (width - w) // 2
    gray = cv2.copyMakeBorder(
        photo.gray, top, height - h - top, left, width - w - left, cv2.BORDER_REPLICATE
    )
    c = photo.camera
    camera = CameraModel(width, height, c.fx, c.fy, c.cx + left, c.cy + top)
    return Photo(photo.name, gray, camera, photo.tag_size_m, photo.reference)


def _scaled_camera(camera: CameraModel, scale: float) -> CameraModel:
    """The same camera with ``scale`` times the pixels (pixel centres stay centres)."""
    h, w = round(camera.height * scale), round(camera.width * scale)
    return CameraModel(
        w,
        h,
        camera.fx * scale,
        camera.fy * scale,
        (camera.cx + 0.5) * scale - 0.5,
        (camera.cy + 0.5) * scale - 0.5,
    )


Method = Callable[[Photo], list[TagDetection]]


def methods() -> dict[str, Method]:
    """pbd's first look (no priors) and the AprilTag library at its defaults and at full
    resolution (every decode it reports, as a user of the library would take them)."""
    perceivers: dict[tuple[int, int], Perceiver] = {}

    def pbd(photo: Photo) -> list[TagDetection]:
        key = (photo.camera.width, photo.camera.height)
        if key not in perceivers:
            perceivers[key] = Perceiver(photo.camera, TagTable([]))
        return perceivers[key].find_tags(photo.gray)

    def library(**options: float) -> Method:
        detector = AprilTagDetector(min_decision_margin=0.0, max_hamming=2, **options)
        return lambda photo: detector.detect(photo.gray)

    return {
        "pbd": pbd,
        "apriltag_defaults": library(quad_decimate=2.0),
        "apriltag_full_resolution": library(quad_decimate=1.0),
    }


def _bins() -> Iterator[tuple[str, float, float]]:
    """(label, lower, upper) of every tag-size bin."""
    for lo, hi in itertools.pairwise(SIZE_BINS_PX):
        label = f"<{hi:g}" if lo == 0 else f">={lo:g}" if hi == float("inf") else f"{lo:g}-{hi:g}"
        yield label, lo, hi


def measure(sets: dict[str, list[Photo]], repeats: int = 3) -> dict:
    """Recall (overall and per size bin), false ids and time per image, per set and method."""
    runners = methods()
    out: dict = {}
    for set_name, photos in sets.items():
        found: dict[str, list[set[int]]] = {m: [] for m in runners}
        times: dict[str, list[float]] = {m: [] for m in runners}
        one_bit: dict[str, list[set[int]]] = {m: [] for m in runners}
        for photo in photos:
            for name, run in runners.items():
                run(photo)  # the first call of a size builds the perceiver
                ms = []
                for _ in range(repeats):
                    start = time.perf_counter()
                    detections = run(photo)
                    ms.append((time.perf_counter() - start) * 1e3)
                times[name].append(float(np.median(ms)))
                found[name].append({d.tag_id for d in detections})
                one_bit[name].append({d.tag_id for d in detections if d.hamming <= 1})
        entry: dict = {"images": len(photos), "tags": sum(len(p.reference) for p in photos)}
        entry["tags_per_bin"] = {
            b: sum(lo <= s < hi for p in photos for s in p.reference.values())
            for b, lo, hi in _bins()
        }
        for name in runners:
            hits = [ids & p.reference.keys() for ids, p in zip(found[name], photos, strict=True)]
            entry[name] = {
                "found": sum(len(h) for h in hits),
                # What pbd accepts: at most one bit corrected (the library corrects two).
                "found_hamming_le_1": sum(
                    len(ids & p.reference.keys())
                    for ids, p in zip(one_bit[name], photos, strict=True)
                ),
                "recall": round(sum(len(h) for h in hits) / max(entry["tags"], 1), 4),
                "found_per_bin": {
                    b: sum(
                        lo <= p.reference[i] < hi
                        for h, p in zip(hits, photos, strict=True)
                        for i in h
                    )
                    for b, lo, hi in _bins()
                },
                "false_ids": sum(
                    len(ids - p.reference.keys())
                    for ids, p in zip(found[name], photos, strict=True)
                ),
                "ms_per_image_median": round(float(np.median(times[name])), 2),
                "ms_per_image_mean": round(float(np.mean(times[name])), 2),
                "missed": {
                    p.name: sorted(p.reference.keys() - ids)
                    for ids, p in zip(found[name], photos, strict=True)
                    if p.reference.keys() - ids
                },
            }
        out[set_name] = entry
    return out


def rotation_poses(photos: list[Photo]) -> dict:
    """Pose errors of pbd and the library against the rotation set's stated geometry."""
    tag_id = next(iter(photos[0].reference))
    table = TagTable([TagMount(tag_id, photos[0].tag_size_m, "tag", "tag", upright=False)])
    library = SafeDetector(families="tag36h11", quad_decimate=1.0)
    poses: dict[str, dict[float, np.ndarray]] = {"pbd": {}, "apriltag": {}}
    for photo in photos:
        result = Perceiver(photo.camera, table).perceive(photo.gray, np.eye(4))
        if result.observations:
            poses["pbd"][photo.turn_deg] = result.observations[0].pose
        cam = photo.camera
        for tag in library.detect(
            photo.gray, True, (cam.fx, cam.fy, cam.cx + 0.5, cam.cy + 0.5), photo.tag_size_m
        ):
            if tag.tag_id == tag_id:
                pose = np.eye(4)
                pose[:3, :3], pose[:3, 3] = tag.pose_R, tag.pose_t.ravel()
                poses["apriltag"][photo.turn_deg] = pose
    out = {}
    for name, by_turn in poses.items():
        if 0.0 not in by_turn:
            out[name] = {"error": "the 0° image's tag was not found"}
            continue
        zero = by_turn[0.0]
        turn_error = [
            abs(np.degrees(rotation_angle(zero[:3, :3], pose[:3, :3])) - abs(turn))
            for turn, pose in by_turn.items()
        ]
        centres = np.array([pose[:3, 3] for pose in by_turn.values()])
        spread = np.linalg.norm(centres - np.median(centres, axis=0), axis=1) * 1e3
        out[name] = {
            "images": len(by_turn),
            "turn_error_deg_median": round(float(np.median(turn_error)), 2),
            "turn_error_deg_max": round(float(np.max(turn_error)), 2),
            "centre_spread_mm_median": round(float(np.median(spread)), 2),
            "centre_spread_mm_max": round(float(np.max(spread)), 2),
        }
    return out


def bars(results: dict) -> dict:
    """The issue's bar: recall >= full-resolution AprilTag at <= 0.6x its time over all
    real images, never below the library's defaults on any set or size bin; no false id."""
    sets = {k: v for k, v in results.items() if isinstance(v, dict) and "tags" in v}
    pbd = sum(s["pbd"]["found"] for s in sets.values())
    full = sum(s["apriltag_full_resolution"]["found"] for s in sets.values())
    time_ratio = sum(s["pbd"]["ms_per_image_mean"] * s["images"] for s in sets.values()) / sum(
        s["apriltag_full_resolution"]["ms_per_image_mean"] * s["images"] for s in sets.values()
    )
    below_defaults = [
        f"{name} {b}"
        for name, s in sets.items()
        for b in s["tags_per_bin"]
        if s["pbd"]["found_per_bin"][b] < s["apriltag_defaults"]["found_per_bin"][b]
    ]
    full_one_bit = sum(s["apriltag_full_resolution"]["found_hamming_le_1"] for s in sets.values())
    return {
        "found_pbd": pbd,
        "found_apriltag_full_resolution": full,
        "found_apriltag_full_resolution_hamming_le_1": full_one_bit,
        "recall_at_least_full_resolution": pbd >= full,
        "recall_at_least_full_resolution_hamming_le_1": pbd >= full_one_bit,
        "time_ratio_to_full_resolution": round(time_ratio, 3),
        "time_at_most_0.6x": time_ratio <= 0.6,
        "below_defaults_in": below_defaults,
        "never_below_defaults": not below_defaults,
        "no_false_id": all(s["pbd"]["false_ids"] == 0 for s in sets.values()),
    }


def run(folders: list[Path], repeats: int = 3) -> dict:
    """The real-image section: every folder's sets, the rotation poses, the bars."""
    sets: dict[str, list[Photo]] = {}
    for folder in folders:
        prefix = "" if folder == IMAGES else f"{folder.name}/"
        sets.update({prefix + k: v for k, v in load_sets(folder).items()})
    results = measure(sets, repeats)
    if "rotation" in sets:
        results["rotation_pose"] = rotation_poses(sets["rotation"])
    results["bars"] = bars(results)
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--images", type=Path, action="append", default=[], help="more sets")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per image")
    args = parser.parse_args()
    results = run([IMAGES, *args.images], args.repeats)
    if args.json:
        print(json.dumps(results))
        return
    for name, entry in results.items():
        if name in ("bars", "rotation_pose"):
            continue
        print(f"{name}: {entry['tags']} tags {entry['tags_per_bin']}")
        for method in methods():
            m = entry[method]
            print(
                f"  {method:26s} {m['found']:3d} found {m['found_per_bin']} "
                f"false {m['false_ids']} {m['ms_per_image_median']:6.2f} ms"
            )
    print(json.dumps(results.get("rotation_pose"), indent=1))
    print(json.dumps(results["bars"], indent=1))


if __name__ == "__main__":
    main()
