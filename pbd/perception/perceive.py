"""One perception cycle: image → tag detections → tag poses → object observations.

This is the single entry point the engine's Perceive primitive and the
``pbd perceive`` command call. It takes everything as arguments (camera model,
camera pose, the tag → object table, optional pose priors) and returns plain data,
so it runs the same on the simulated and the real cell.
"""

from __future__ import annotations

import logging
import math
import time
from collections import Counter
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any

import numpy as np

from pbd.geometry import Matrix, invert, matrix_to_quat
from pbd.perception.camera import CameraModel
from pbd.perception.detector import (
    AprilTagDetector,
    QuadCandidates,
    TagDetection,
    TagDetector,
    as_gray,
)
from pbd.perception.pose import (
    PoseCandidate,
    choose_candidate,
    refine_object_poses,
    square_points,
    tag_candidates,
)
from pbd.perception.refine import REFUSED, refine_corners
from pbd.perception.resting import resting_height
from pbd.perception.scene_memory import ObjectEstimate, ObjectObservation
from pbd.perception.sim_camera import TAG_DICTIONARIES

WORLD_UP = np.array([0.0, 0.0, 1.0])
CANDIDATE_SEARCH = ("always", "without_priors", "never")
#: Quads whose side (the square root of their area) is larger are left to the fast pass,
#: so rescue windows stay few and small. The side, not the width: a tag seen at a grazing
#: angle is wide and thin, and the decimated pass loses it (measured on the real
#: photographs, a 65 mm tag turned 70°: 118 px wide, 60 px side, found only in a window).
RESCUE_MAX_PX = 64.0
RESCUE_MIN_PX = 8.0
RESCUE_MARGIN, RESCUE_MARGIN_PX = 0.25, 3.0  # the white ring (span / 8) and a few pixels
#: Threshold-stage contrast floors (grey levels) of the fast pass (decimated, blurred: the
#: blur already damps the noise) and of the full-resolution windows (see ``Perceiver``).
FAST_PASS_MIN_CONTRAST = 10
ROI_MIN_CONTRAST = 25
log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TagMount:
    """Where one tag sits on one object instance.

    ``upright`` says the object stands on the table (its z axis is world up), which
    fixes the angle between the tag normal and world up and so helps the ambiguity.
    ``object_size`` (x, y, z about the base's centre) lets the perceiver tell what
    rests on this object: its top face is a surface others stand on.
    """

    tag_id: int
    size_m: float
    instance_id: str
    object_type: str
    object_T_tag: np.ndarray = field(default_factory=lambda: np.eye(4))
    family: str = "tag36h11"
    upright: bool = True
    object_size: tuple[float, float, float] | None = None

    @cached_property
    def tag_T_object(self) -> Matrix:
        """``object_T_tag`` inverted, once: every sighting of the tag needs it."""
        return invert(self.object_T_tag)

    @cached_property
    def corners_in_object(self) -> np.ndarray:
        """The tag's corners (TL, TR, BR, BL, (4, 3)) in the object frame, once."""
        return square_points(self.size_m) @ self.object_T_tag[:3, :3].T + self.object_T_tag[:3, 3]


class TagTable:
    """The tag → object table: which decoded tag belongs to which instance, and where."""

    def __init__(self, mounts: Iterable[TagMount]) -> None:
        self._mounts: dict[tuple[str, int], TagMount] = {}
        for m in mounts:
            key = (m.family, m.tag_id)
            if key in self._mounts:
                raise ValueError(
                    f"tag {m.family}:{m.tag_id} is mounted twice "
                    f"({self._mounts[key].instance_id}, {m.instance_id})"
                )
            if m.size_m <= 0.0:
                raise ValueError(f"tag {m.family}:{m.tag_id} has a non-positive size")
            self._mounts[key] = m

    def get(self, family: str, tag_id: int) -> TagMount | None:
        return self._mounts.get((family, tag_id))

    @cached_property
    def sizes(self) -> dict[str, tuple[float, float, float]]:
        """Each instance's size, where its mounts give one."""
        return {m.instance_id: m.object_size for m in self._mounts.values() if m.object_size}

    def for_instance(self, instance_id: str) -> list[TagMount]:
        return [m for m in self._mounts.values() if m.instance_id == instance_id]

    @property
    def families(self) -> tuple[str, ...]:
        return tuple(sorted({f for f, _ in self._mounts}))

    def __iter__(self) -> Iterator[TagMount]:
        return iter(self._mounts.values())

    def __len__(self) -> int:
        return len(self._mounts)


@dataclass(frozen=True)
class TagPose:
    """The pose chosen for one detected tag, with both IPPE candidates kept."""

    detection: TagDetection
    mount: TagMount
    cam_T_tag: Matrix
    rms_px: float
    candidates: tuple[PoseCandidate, ...]
    chosen: int
    margin: float  # cost gap to the rejected candidate: small means ambiguous


@dataclass(frozen=True)
class PerceptionResult:
    """Everything one image yielded: raw detections, tag poses, object observations."""

    detections: list[TagDetection]
    tags: list[TagPose]
    observations: list[ObjectObservation]
    unknown: list[TagDetection]  # decoded tags that are not in the tag table
    #: Wall time per stage (ms): ``detect`` (incl. re-detection around priors), ``refine``
    #: (edge refit) and ``pose`` (candidates, ambiguity and fusion).
    timings_ms: dict[str, float] = field(default_factory=dict)
    #: Tags decoded and then not used, with why: too many bits corrected or too small a
    #: decision margin (the full-frame pass), corners their own edges refuse, an id seen
    #: twice in one image (``pbd perceive --image`` draws them).
    rejected: list[tuple[TagDetection, str]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (poses as position + quaternion ``x, y, z, w``)."""
        return {
            "detections": [
                {
                    "family": d.family,
                    "tag_id": d.tag_id,
                    "corners_px": d.corners.round(3).tolist(),
                    "hamming": d.hamming,
                    "decision_margin": round(d.decision_margin, 2),
                }
                for d in self.detections
            ],
            "tags": [
                {
                    "family": t.detection.family,
                    "tag_id": t.detection.tag_id,
                    "instance_id": t.mount.instance_id,
                    "camera_T_tag": pose_to_dict(t.cam_T_tag),
                    "rms_px": round(t.rms_px, 4),
                    "ambiguity_margin": round(min(t.margin, 1e6), 3),
                }
                for t in self.tags
            ],
            "objects": [
                {
                    "instance_id": o.instance_id,
                    "object_type": o.object_type,
                    "world_T_object": pose_to_dict(o.pose),
                    "tag_ids": list(o.tag_ids),
                    "reprojection_error_px": round(o.reprojection_error_px, 4),
                    "stamp": o.stamp,
                }
                for o in self.observations
            ],
            "unknown_tags": [{"family": d.family, "tag_id": d.tag_id} for d in self.unknown],
            "rejected_tags": [
                {
                    "family": d.family,
                    "tag_id": d.tag_id,
                    "why": why,
                    "corners_px": d.corners.round(3).tolist(),
                }
                for d, why in self.rejected
            ],
            "timings_ms": {k: round(v, 3) for k, v in self.timings_ms.items()},
        }


def pose_to_dict(pose: Matrix) -> dict[str, dict[str, float]]:
    """Pose as ``{"position": {x,y,z}, "orientation": {x,y,z,w}}`` (metres)."""
    q = matrix_to_quat(pose[:3, :3])
    p = pose[:3, 3]
    return {
        "position": {
            "x": round(float(p[0]), 6),
            "y": round(float(p[1]), 6),
            "z": round(float(p[2]), 6),
        },
        "orientation": {k: round(v, 8) for k, v in zip("xyzw", q, strict=True)},
    }


class Perceiver:
    """A camera, a tag table and a detector, ready to turn images into observations.

    The default detector is pupil-apriltags at ``quad_decimate=1.5, quad_sigma=0.8``:
    measured on the benchmark's renders, decimation halves the quad search at full
    recall on clean images to 1 m, and the light blur damps the noise (unblurred, noise
    makes the quad search 5-10x slower). Neither costs accuracy:
    ``refine`` refits every detected tag's edges on the full-resolution pixels
    (:mod:`.refine`). What the fast pass misses (small, blurred, low-contrast tags:
    on camera-like renders it finds under half of the 20 px tags) is searched again at
    full resolution, unblurred (``roi_detector``), in small windows only:

    * with priors (``redetect``), around each tag a prior predicts that was not found;
    * without priors, a first look (``candidate_search="without_priors"``, the default;
      ``"always"`` also on frames with priors, ``"never"`` not at all): the fast pass is
      then ``first_look_detector`` (the AprilTag library's own defaults, ``quad_decimate=2``
      unblurred, with the fast pass's contrast floor), and every quad candidate
      (:class:`~.detector.QuadCandidates`, OpenCV aruco's contour stage, 1-2 ms a 640x480
      frame) that no detected tag covers is either taken as aruco decoded it, once its
      code checks out at most one bit off, or, up to ``RESCUE_MAX_PX`` of side, searched
      in a window of its own. Chosen on real photographs
      (``benchmarks/perception_real.py``): a first look decimated 3x and blurred, which
      renders favoured, lost tags the library's defaults find (thin tags at grazing
      angles, whose border merges with what holds them, so that no candidate quad is
      proposed); at its defaults the first look finds every tag they find, and the
      candidates add the small ones (see ``docs/perception.md`` for the figures).

    Both default detectors leave regions fainter than a contrast floor out of their quad
    search (``FAST_PASS_MIN_CONTRAST``, ``ROI_MIN_CONTRAST``; libapriltag's own floor is 5
    grey levels). At 5, noise on flat ground passes the threshold stage as thousands of
    speckle components that the clustering then sorts: measured, a window around a
    tag on a noisy frame took 1 ms at 5 and 0.04 ms at 25, and the fast pass on noisy
    frames 2.8-3.4 ms at 5 and 2.2-2.3 ms at 10 (a clean frame 2.1 ms either way). The
    tags and corners found are the same (every frame of the benchmark, with priors and
    without): a tag fainter than the floor fails ``AprilTagDetector``'s decision margin of
    15 levels anyway.

    ``response_gamma`` is the camera's encoding exponent (1 for a linear sensor and for
    the sim; about 2.2 for webcams and sRGB video): the edge refit models a linear step,
    so it reads the pixels through the inverse curve. Measured on camera-like renders
    (gamma 2.2, blur): left at 1, refitted corners sit 0.25 px inside the true ones (the
    tag looks 2 % smaller, so 2 % too far); linearised, 0.01 px.
    """

    def __init__(
        self,
        camera: CameraModel,
        tag_table: TagTable,
        detector: TagDetector | None = None,
        *,
        refine: bool = True,
        redetect: bool = True,
        roi_detector: TagDetector | None = None,
        world_up: Sequence[float] = WORLD_UP,
        surface_z: float | None = None,
        candidate_search: str = "without_priors",
        candidates: QuadCandidates | None = None,
        first_look_detector: TagDetector | None = None,
        response_gamma: float = 1.0,
    ) -> None:
        if candidate_search not in CANDIDATE_SEARCH:
            raise ValueError(
                f"candidate_search must be one of {CANDIDATE_SEARCH}, got {candidate_search!r}"
            )
        self.camera = camera
        self.tag_table = tag_table
        families = tag_table.families or ("tag36h11",)
        self.detector = (
            detector
            if detector is not None
            else AprilTagDetector(
                families,
                quad_decimate=1.5,
                quad_sigma=0.8,
                min_white_black_diff=FAST_PASS_MIN_CONTRAST,
            )
        )
        self.roi_detector = (
            roi_detector
            if roi_detector is not None
            else AprilTagDetector(families, min_white_black_diff=ROI_MIN_CONTRAST)
        )
        if response_gamma <= 0.0:
            raise ValueError(f"response_gamma must be positive, got {response_gamma}")
        self.response_gamma = response_gamma
        self._linearise = (
            None
            if response_gamma == 1.0
            else np.clip(
                np.rint(255.0 * (np.arange(256) / 255.0) ** response_gamma), 0, 255
            ).astype(np.uint8)
        )
        self.candidate_search = candidate_search
        self.candidates = candidates if candidates is not None else QuadCandidates(families[0])
        self.first_look_detector = (
            first_look_detector
            if first_look_detector is not None
            else AprilTagDetector(
                families, quad_decimate=2.0, min_white_black_diff=FAST_PASS_MIN_CONTRAST
            )
        )
        self.refine = refine
        self.redetect = redetect
        self.world_up = np.asarray(world_up, dtype=float) / np.linalg.norm(world_up)
        self.surface_z = surface_z

    def perceive(
        self,
        image: np.ndarray,
        world_T_camera: np.ndarray,
        stamp: float = 0.0,
        priors: Mapping[str, np.ndarray] | None = None,
    ) -> PerceptionResult:
        """Detect, solve and fuse; ``priors`` maps instance id → last known world pose."""
        image = as_gray(image)
        world_T_camera = np.asarray(world_T_camera, dtype=float)
        cam_T_world = invert(world_T_camera)
        up_cam = cam_T_world[:3, :3] @ self.world_up
        clock = [time.perf_counter()]
        detections, rejected = self._detect(image, cam_T_world, priors)
        clock.append(time.perf_counter())
        if self.refine and detections:
            detections, refused = self._refine(image, detections)
            rejected += [(d, "its corners disagree with its edges (refit refused)")
                         for d in refused]  # fmt: skip
        clock.append(time.perf_counter())
        tags: list[TagPose] = []
        unknown: list[TagDetection] = []
        by_instance: dict[str, list[TagPose]] = {}
        counts = Counter((d.family, d.tag_id) for d in detections)
        for det in detections:
            mount = self.tag_table.get(det.family, det.tag_id)
            if mount is None:
                unknown.append(det)
                continue
            if counts[(det.family, det.tag_id)] > 1:
                rejected.append((det, f"id seen {counts[(det.family, det.tag_id)]} times"))
                log.warning(
                    "tag %s:%d seen %d times in one image: ignored (which one is %s?)",
                    det.family,
                    det.tag_id,
                    counts[(det.family, det.tag_id)],
                    mount.instance_id,
                )
                continue
            candidates = tag_candidates(det.corners, mount.size_m, self.camera)
            prior = None
            if priors is not None and mount.instance_id in priors:
                prior = cam_T_world @ np.asarray(priors[mount.instance_id]) @ mount.object_T_tag
            chosen, margin = choose_candidate(
                candidates,
                prior_cam_T_tag=prior,
                up_cam=up_cam if mount.upright else None,
                expected_up_cos=float(mount.object_T_tag[2, 2]) if mount.upright else None,
            )
            tp = TagPose(
                det,
                mount,
                candidates[chosen].cam_T_tag,
                candidates[chosen].rms_px,
                tuple(candidates),
                chosen,
                margin,
            )
            tags.append(tp)
            by_instance.setdefault(mount.instance_id, []).append(tp)
        observations = self._fuse(
            list(by_instance.values()), world_T_camera, up_cam, stamp, priors or {}
        )
        clock.append(time.perf_counter())
        timings = {
            stage: (end - start) * 1e3
            for stage, start, end in zip(
                ("detect", "refine", "pose"), clock[:-1], clock[1:], strict=True
            )
        }
        return PerceptionResult(detections, tags, observations, unknown, timings, rejected)

    def find_tags(
        self,
        image: np.ndarray,
        world_T_camera: np.ndarray | None = None,
        priors: Mapping[str, np.ndarray] | None = None,
    ) -> list[TagDetection]:
        """The detection half of :meth:`perceive`: every decoded tag, corners refitted
        (``world_T_camera`` is needed only with ``priors``)."""
        if priors and world_T_camera is None:
            raise ValueError("find_tags with priors needs world_T_camera")
        image = as_gray(image)
        cam_T_world = invert(np.asarray(world_T_camera, dtype=float)) if priors else np.eye(4)
        detections, _ = self._detect(image, cam_T_world, priors)
        return self._refine(image, detections)[0] if self.refine and detections else detections

    def _detect(
        self, image: np.ndarray, cam_T_world: Matrix, priors: Mapping[str, np.ndarray] | None
    ) -> tuple[list[TagDetection], list[tuple[TagDetection, str]]]:
        """Fast pass, then the full-resolution windows (around priors or candidates); and
        what the fast pass decoded but did not trust, with why, unless a window found it."""
        search = self.candidate_search == "always" or (
            self.candidate_search == "without_priors" and not priors
        )
        fast = self.first_look_detector if search else self.detector
        detections = fast.detect(image)
        if self.redetect and priors:
            detections += self._redetect(image, cam_T_world, priors, detections)
        if search:
            detections += self._rescue(image, detections)
        found = {(d.family, d.tag_id) for d in detections}
        rejected = [(d, why) for d, why in getattr(fast, "rejected", ())
                    if (d.family, d.tag_id) not in found]  # fmt: skip
        return detections, rejected

    def _refine(
        self, image: np.ndarray, detections: list[TagDetection]
    ) -> tuple[list[TagDetection], list[TagDetection]]:
        """Refit every tag's edges; a quad its own pixels refuse is detected again at full
        resolution around where it was, and dropped if the pixels refuse that one too.
        Returns the tags kept and the ones dropped."""
        refined, status = _refit(image, detections, self._linearise)
        out, dropped = [], []
        for det, corners, st in zip(detections, refined, status, strict=True):
            if st != REFUSED:
                out.append(replace(det, corners=corners))
                continue
            again = self._search(image, det.corners, det.family, det.tag_id)
            if again is not None:
                [corners2], [st2] = _refit(image, [again], self._linearise)
                if st2 != REFUSED:
                    out.append(replace(again, corners=corners2))
                    continue
            dropped.append(det)
            log.debug(
                "tag %s:%d dropped: its corners disagree with its edges", det.family, det.tag_id
            )
        return out, dropped

    def _search(
        self, image: np.ndarray, corners: np.ndarray, family: str, tag_id: int
    ) -> TagDetection | None:
        """Run the ROI detector in a window of three tag widths around ``corners``."""
        h, w = image.shape[:2]
        span = float(np.ptp(corners, axis=0).max())
        lo = np.floor(corners.min(axis=0) - span).astype(int)
        hi = np.ceil(corners.max(axis=0) + span).astype(int)
        x0, y0 = max(lo[0], 0), max(lo[1], 0)
        x1, y1 = min(hi[0], w), min(hi[1], h)
        if span < 8.0 or x1 - x0 < 16 or y1 - y0 < 16:
            return None
        for d in self.roi_detector.detect(image[y0:y1, x0:x1]):
            if (d.family, d.tag_id) == (family, tag_id):
                return replace(d, corners=d.corners + np.array([x0, y0], float))
        return None

    def _rescue(self, image: np.ndarray, found: list[TagDetection]) -> list[TagDetection]:
        """Full-resolution windows around quad candidates no detected tag covers."""
        h, w = image.shape[:2]
        have = {(d.family, d.tag_id) for d in found}
        # Bounding boxes (x0, y0, x1, y1) of the tags found so far, as plain floats: this
        # loop runs per candidate, where numpy calls on tiny arrays would cost the most.
        boxes = [_box(d.corners) for d in found]
        out: list[TagDetection] = []

        def covered(box: tuple[float, float, float, float]) -> bool:
            """Whether the box's centre lies in a found tag's box."""
            x, y = (box[0] + box[2]) / 2.0, (box[1] + box[3]) / 2.0
            return any(x0 <= x <= x1 and y0 <= y <= y1 for x0, y0, x1, y1 in boxes)

        decoded, quads = self.candidates.find(image)
        for det in decoded:
            if (det.family, det.tag_id) in have or covered(_box(det.corners)):
                continue
            checked = self.candidates.check(image, det)
            if checked is None:
                quads.append(det.corners)  # AprilTag may read it: look again
                continue
            out.append(checked)
            have.add((det.family, det.tag_id))
            boxes.append(_box(det.corners))
        for quad in quads:
            box = _box(quad)
            span = max(box[2] - box[0], box[3] - box[1])
            if span < RESCUE_MIN_PX or _side(quad) > RESCUE_MAX_PX or covered(box):
                continue
            margin = span * RESCUE_MARGIN + RESCUE_MARGIN_PX
            # Window edges on AprilTag's 4-pixel threshold tiles: the window is then
            # thresholded as the whole image would be.
            x0, y0 = np.maximum(np.floor((quad.min(axis=0) - margin) / 4).astype(int) * 4, 0)
            x1, y1 = np.minimum(np.ceil((quad.max(axis=0) + margin) / 4).astype(int) * 4, (w, h))
            for d in self.roi_detector.detect(image[y0:y1, x0:x1]):
                if (d.family, d.tag_id) in have:
                    continue
                det = replace(d, corners=d.corners + np.array([x0, y0], float))
                out.append(det)
                have.add((d.family, d.tag_id))
                boxes.append(_box(det.corners))
        return out

    def _redetect(
        self,
        image: np.ndarray,
        cam_T_world: Matrix,
        priors: Mapping[str, np.ndarray],
        found: list[TagDetection],
    ) -> list[TagDetection]:
        """Search windows around tags the priors put in view but the fast pass missed."""
        have = {(d.family, d.tag_id) for d in found}
        out = []
        for mount in self.tag_table:
            if (mount.family, mount.tag_id) in have or mount.instance_id not in priors:
                continue
            cam_T_tag = cam_T_world @ np.asarray(priors[mount.instance_id]) @ mount.object_T_tag
            pts = square_points(mount.size_m) @ cam_T_tag[:3, :3].T + cam_T_tag[:3, 3]
            if np.any(pts[:, 2] <= 0.01) or cam_T_tag[:3, 2] @ cam_T_tag[:3, 3] >= 0.0:
                continue
            found_again = self._search(image, self.camera.project(pts), mount.family, mount.tag_id)
            if found_again is not None:
                out.append(found_again)
                have.add((mount.family, mount.tag_id))
        return out

    def _fuse(
        self,
        groups: list[list[TagPose]],
        world_T_camera: Matrix,
        up_cam: np.ndarray,
        stamp: float,
        priors: Mapping[str, np.ndarray],
    ) -> list[ObjectObservation]:
        """One observation per instance: its least ambiguous tag seeds the object pose,
        which is then refined over all its tags' corners (all instances in one solve).
        With ``surface_z``, a standing object found resting on a surface
        (:func:`~.resting.resting_height`) is refined again with its base held to it."""
        seeds, obj_pts, img_pts = [], [], []
        for tps in groups:
            seed = max(tps, key=lambda t: t.margin)
            seeds.append(seed.cam_T_tag @ seed.mount.tag_T_object)
            obj_pts.append(np.vstack([t.mount.corners_in_object for t in tps]))
            img_pts.append(np.vstack([t.detection.corners for t in tps]))
        upright = [all(t.mount.upright for t in tps) for tps in groups]
        refined = refine_object_poses(
            seeds, obj_pts, img_pts, self.camera, up_cam=up_cam, upright=upright
        )
        if self.surface_z is not None:
            camera_level = float(self.world_up @ world_T_camera[:3, 3])
            heights = [
                resting_height(
                    world_T_camera @ pose, tps[0].mount.instance_id, self.surface_z, priors,
                    self.tag_table.sizes, self.world_up,
                )
                if standing
                else None
                for tps, (pose, _), standing in zip(groups, refined, upright, strict=True)
            ]  # fmt: skip
            if any(h is not None for h in heights):
                refined = refine_object_poses(
                    [pose for pose, _ in refined], obj_pts, img_pts, self.camera,
                    up_cam=up_cam, upright=upright,
                    levels=[None if h is None else h - camera_level for h in heights],
                )  # fmt: skip
        return [
            ObjectObservation(
                instance_id=tps[0].mount.instance_id,
                object_type=tps[0].mount.object_type,
                pose=world_T_camera @ cam_T_object,
                stamp=stamp,
                tag_ids=tuple(sorted(t.detection.tag_id for t in tps)),
                reprojection_error_px=rms,
            )
            for tps, (cam_T_object, rms) in zip(groups, refined, strict=True)
        ]


def _side(quad: np.ndarray) -> float:
    """A quad's side as the fast pass sees it: the square root of its area (a tag seen at
    a grazing angle is wide but thin, and thin is what decimation loses)."""
    (x0, y0), (x1, y1), (x2, y2), (x3, y3) = quad.tolist()
    return math.sqrt(abs((x0 - x2) * (y1 - y3) - (x1 - x3) * (y0 - y2)) / 2.0)


def _box(corners: np.ndarray) -> tuple[float, float, float, float]:
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])


def _refit(
    image: np.ndarray, detections: Sequence[TagDetection], response: np.ndarray | None
) -> tuple[list[np.ndarray], list[str]]:
    """Edge refit of ``detections``, the pixels read through ``response`` (the inverse
    camera curve, or None for a linear camera)."""
    cells = [TAG_DICTIONARIES[d.family][1] + 2 for d in detections]
    return refine_corners(image, [d.corners for d in detections], cells, response=response)


def perceive(
    image: np.ndarray,
    camera: CameraModel,
    world_T_camera: np.ndarray,
    tag_table: TagTable,
    *,
    stamp: float = 0.0,
    priors: Mapping[str, np.ndarray] | None = None,
    detector: TagDetector | None = None,
) -> PerceptionResult:
    """One-shot convenience over :class:`Perceiver` (builds a detector if none is given)."""
    return Perceiver(camera, tag_table, detector).perceive(image, world_T_camera, stamp, priors)


def expected_visible(
    camera: CameraModel,
    world_T_camera: np.ndarray,
    tag_table: TagTable,
    estimates: Iterable[ObjectEstimate],
    *,
    min_tag_px: float = 12.0,
    margin_px: float = 4.0,
) -> list[str]:
    """Instances whose last known pose puts a tag, facing the camera and large enough to
    decode, inside the image: what ``SceneMemory.mark_not_seen`` should hear about when
    they were not detected."""
    cam_T_world = invert(np.asarray(world_T_camera, dtype=float))
    out = []
    for est in estimates:
        if est.held:
            continue
        for mount in tag_table.for_instance(est.instance_id):
            cam_T_tag = cam_T_world @ est.pose @ mount.object_T_tag
            centre = cam_T_tag[:3, 3]
            if centre[2] <= 0.0 or cam_T_tag[:3, 2] @ centre >= 0.0:
                continue
            apparent_px = (
                camera.fx
                * mount.size_m
                * abs(cam_T_tag[:3, 2] @ centre)
                / (np.linalg.norm(centre) * centre[2])
            )
            if apparent_px >= min_tag_px and camera.sees(centre, margin_px + apparent_px / 2):
                out.append(est.instance_id)
                break
    return out
