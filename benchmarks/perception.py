"""Tag-pose benchmark: our pipeline vs raw pupil-apriltags vs OpenCV aruco, in one run.

Rendered 640x480 and 1280x720 images of four 40 mm tags (on the top faces of boxes)
seen from 0.2, 0.5 and 1.0 m, clean and degraded (blur, noise, low contrast). Each
scene is a short sequence: the in-hand camera jitters by a few millimetres and
degrees between frames, so the pipeline can track (the scene memory's last pose is
the prior for the two-solution ambiguity), as it does on the cell.

Reported per method and image size: ``ms_per_frame`` (median, detection + pose of
all tags of a frame; for ours also ``stage_ms_median``, the perceiver's own split into
detection, edge refit and pose, and ``first_frame_ms``, the untimed first frame of a
process, which loads the compiled kernels; ``ms_per_frame_with_priors`` from a scene's
second frame on, and the same frames' ``cpu_ms_per_frame_with_priors``, process time,
which the other loads of a shared machine disturb less); per condition and distance:
translation error of the tag
centre (median, p95, mm), rotation error (median, deg), recall, the rate of
flipped solutions (an estimate nearer the mirror IPPE solution of the true corners
than the truth, where the two differ by more than 5°; overall and while tracking,
i.e. from a scene's second frame on), and false ids. Also
the corner offsets of every backend against the rendered truth (the measurement
the detector choice rests on).

Renders use a fine tag supersampling (``tag_supersample_px=1024``) so the renderer's
own quantisation (<0.01 px) stays far below what is measured.

Real photographs come first (``real``, :mod:`perception_real`: recall, false ids and
time per image against the AprilTag library on camera photographs, by tag size, and the
pose error on the rotation set); the detector's defaults are chosen on them, the renders
second.

    python benchmarks/perception.py --json        # one JSON object on stdout
    python benchmarks/perception.py --json --only priors   # 640x480 tracking only (~1 min)
    python benchmarks/perception.py --json --only real     # the real photographs (~10 s)

``--only priors`` runs just the 640x480 tracking frames, every method and condition, on
the same frames as the full run (they come first from the same seed): the with-priors
figure and its peers, for comparing a change before and after. It writes no results
file unless ``--out`` is given.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import cv2
import numba
import numpy as np
import pupil_apriltags

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import perception_real

from pbd.geometry import axis_angle, invert, rotation_angle, transform
from pbd.perception import (
    AprilTagDetector,
    CameraModel,
    Perceiver,
    SceneMemory,
    SimCamera,
    SimObject,
    SimScene,
    SimTable,
    TagFace,
    TagMount,
    TagTable,
)

# pupil-apriltags' own Detector with only its destructor order fixed (see detector.py).
from pbd.perception.detector import QuadCandidates
from pbd.perception.detector import _SafeDetector as SafeDetector
from pbd.perception.image_model import CAMERA_LIKE, CAMERA_LIKE_VIDEO, ImageModel
from pbd.perception.pose import square_points, tag_candidates
from pbd.perception.refine import refine_corners
from pbd.perception.sim_camera import tag_corners

TAG = 0.04
BOX = (0.05, 0.05, 0.03)
TOP = transform(None, (0.0, 0.0, BOX[2]))
IDS = (0, 1, 2, 3)
SIZES = {"640x480": (640, 480, 60.0), "1280x720": (1280, 720, 69.4)}
DISTANCES = (0.2, 0.5, 1.0)
CONDITIONS = {
    "clean": {},
    "degraded": {"blur_sigma_px": 1.0, "noise_sigma": 3.0, "contrast": 0.5},
    "camera_like": {"image_model": CAMERA_LIKE},
}
# First look (no priors, a fresh pipeline per frame): tags of these sides on screen.
FIRST_LOOK_PX = (12, 16, 20, 30, 50)
FIRST_LOOK_CONDITIONS: dict[str, ImageModel | None] = {
    "clean": None,
    "camera_like": CAMERA_LIKE,
    "camera_like_video": CAMERA_LIKE_VIDEO,
}
FIRST_LOOK_TAGS = 12
FIRST_LOOK_FRAMES = 8
FIRST_LOOK_HEIGHT_M = 0.6
# Camera motion during the exposure: per axis, normal with these deviations (m/s, rad/s).
SPEED_SIGMA = (0.05, 0.1)
FLIP_MIN_GAP_DEG = 5.0
# pupil-apriltags' tag frame is ours turned half a turn about y (its z points into the tag).
PUPIL_TO_OURS = axis_angle([0.0, 1.0, 0.0], np.pi)


class PbdMethod:
    """Our pipeline: corrected pupil corners, edge refit, IPPE + priors, memory tracking."""

    name = "pbd"

    def __init__(self, camera: CameraModel) -> None:
        self.camera = camera
        self.table = TagTable([TagMount(i, TAG, f"box#{i}", "box", TOP) for i in IDS])
        self.perceiver = Perceiver(camera, self.table)
        self.memory = SceneMemory()
        self.stage_ms: list[dict[str, float]] = []  # the perceiver's own timing per frame
        # Untimed first frame: a process loads the compiled kernels on first use.
        facing = transform(axis_angle([1, 0, 0], np.pi), (0.0, 0.0, 0.4))
        scene = SimScene(tags=[TagFace(0, TAG, facing)])
        t0 = time.perf_counter()
        self.perceiver.perceive(SimCamera(camera).render(scene, np.eye(4)), np.eye(4))
        self.warmup_ms = (time.perf_counter() - t0) * 1e3

    def reset(self) -> None:
        self.memory = SceneMemory()

    def set_condition(self, degradation: dict) -> None:
        """Configure the perceiver as a user would for this camera: its response curve."""
        model = degradation.get("image_model")
        gamma = model.gamma if model is not None else 1.0
        if gamma != self.perceiver.response_gamma:
            self.perceiver = Perceiver(self.camera, self.table, response_gamma=gamma)

    def run(
        self, img: np.ndarray, world_T_camera: np.ndarray, stamp: float
    ) -> dict[int, np.ndarray]:
        priors = {e.instance_id: e.pose for e in self.memory.instances()}
        result = self.perceiver.perceive(img, world_T_camera, stamp, priors)
        self.stage_ms.append(result.timings_ms)
        self.memory.update(result.observations, stamp)
        cam_T_world = invert(world_T_camera)
        out = {
            int(o.instance_id.split("#")[1]): cam_T_world @ o.pose @ TOP
            for o in result.observations
        }
        for d in result.unknown:
            out[d.tag_id] = np.eye(4)
        return out


class PupilRaw:
    """pupil-apriltags as shipped: its corners and its own pose estimate."""

    name = "pupil_apriltags"

    def __init__(self, camera: CameraModel) -> None:
        self.detector = SafeDetector(families="tag36h11", quad_decimate=1.0, refine_edges=1)
        self.params = (camera.fx, camera.fy, camera.cx, camera.cy)

    def reset(self) -> None:
        """Stateless."""

    def run(self, img, world_T_camera, stamp) -> dict[int, np.ndarray]:
        out = {}
        for d in self.detector.detect(
            img, estimate_tag_pose=True, camera_params=self.params, tag_size=TAG
        ):
            out[int(d.tag_id)] = transform(d.pose_R @ PUPIL_TO_OURS, np.ravel(d.pose_t))
        return out


class PupilDefaults(PupilRaw):
    """pupil-apriltags at its shipped defaults (``quad_decimate=2.0``), its own pose."""

    name = "pupil_apriltags_defaults"

    def __init__(self, camera: CameraModel) -> None:
        self.detector = SafeDetector(families="tag36h11")
        self.params = (camera.fx, camera.fy, camera.cx, camera.cy)


class ArucoRaw:
    """OpenCV aruco (APRILTAG dictionary) + solvePnP IPPE_SQUARE, best-reprojection pose."""

    def __init__(self, camera: CameraModel, refinement: int, name: str) -> None:
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = refinement
        dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
        self.detector = cv2.aruco.ArucoDetector(dictionary, params)
        self.camera = camera
        self.name = name

    def reset(self) -> None:
        """Stateless."""

    def run(self, img, world_T_camera, stamp) -> dict[int, np.ndarray]:
        corners, ids, _ = self.detector.detectMarkers(img)
        out = {}
        if ids is None:
            return out
        for c, i in zip(corners, ids.ravel(), strict=True):
            ok, rvec, tvec = cv2.solvePnP(
                square_points(TAG),
                c.reshape(4, 1, 2),
                self.camera.matrix,
                self.camera.dist_coeffs,
                flags=cv2.SOLVEPNP_IPPE_SQUARE,
            )
            if ok:
                out[int(i)] = transform(cv2.Rodrigues(rvec)[0], tvec.ravel())
        return out


def twist(rng: np.random.Generator) -> np.ndarray:
    """A camera velocity during the exposure (camera frame): an arm moving slowly."""
    return np.concatenate((rng.normal(0.0, SPEED_SIGMA[0], 3), rng.normal(0.0, SPEED_SIGMA[1], 3)))


def mirror_pose(camera: CameraModel, cam_T_tag: np.ndarray) -> np.ndarray:
    """The other IPPE solution for the tag's true (noise-free) corners: where a flip lands."""
    corners = camera.project(square_points(TAG) @ cam_T_tag[:3, :3].T + cam_T_tag[:3, 3])
    candidates = tag_candidates(corners, TAG, camera)
    return max(
        candidates, key=lambda c: rotation_angle(c.cam_T_tag[:3, :3], cam_T_tag[:3, :3])
    ).cam_T_tag


def is_flipped(est: np.ndarray, truth: np.ndarray, mirror: np.ndarray) -> int:
    """1 if the estimate is nearer the mirror solution than the truth (and they differ)."""
    gap = np.degrees(rotation_angle(mirror[:3, :3], truth[:3, :3]))
    to_truth = rotation_angle(est[:3, :3], truth[:3, :3])
    to_mirror = rotation_angle(est[:3, :3], mirror[:3, :3])
    return int(gap > FLIP_MIN_GAP_DEG and to_mirror < to_truth)


def make_scene(rng: np.random.Generator, distance: float, hfov_deg: float):
    """Four boxes in a square that fits the view, and a camera pose looking down at them."""
    # Centres at least 70 mm apart (boxes are 50 mm), within the middle of the view.
    spread = max(0.07, distance * np.tan(np.radians(hfov_deg) / 2.0) * 0.45)
    objects = []
    for k, tag_id in enumerate(IDS):
        x = (k % 2 - 0.5) * spread + rng.uniform(-0.003, 0.003)
        y = (k // 2 - 0.5) * max(0.07, spread * 0.75) + rng.uniform(-0.003, 0.003)
        yaw = rng.uniform(-np.pi, np.pi)
        objects.append(
            SimObject(
                BOX, transform(axis_angle([0, 0, 1], yaw), (x, y, 0.0)), [TagFace(tag_id, TAG, TOP)]
            )
        )
    tilt_axis = np.array([*rng.normal(size=2), 0.0])
    rot = (
        axis_angle([0, 0, 1], rng.uniform(-np.pi, np.pi))
        @ axis_angle(tilt_axis, rng.uniform(0.0, np.radians(15)))
        @ axis_angle([1, 0, 0], np.pi)
    )
    # Aim the optical axis at the centre of the tags, ``distance`` away along it.
    eye = np.array([0.0, 0.0, BOX[2]]) - rot[:, 2] * distance
    return SimScene(table=SimTable(), objects=objects), transform(rot, eye)


def jitter(rng: np.random.Generator, pose: np.ndarray) -> np.ndarray:
    """Small in-hand camera motion between frames: ~2 mm, ~0.5°."""
    delta = transform(
        axis_angle(rng.normal(size=3), np.radians(rng.uniform(0, 0.5))), rng.normal(0.0, 0.002, 3)
    )
    return pose @ delta


def corner_offsets(
    camera: CameraModel, rng: np.random.Generator, n: int, image_model: ImageModel | None = None
) -> dict:
    """Mean corner offset, radial offset and rms of each backend against rendered truth
    (with an ``image_model``: under its camera effects, motion blur included)."""
    sim = SimCamera(camera, tag_supersample_px=1024, rng=rng, image_model=image_model)
    backends = {
        "pupil_apriltags_raw": SafeDetector(families="tag36h11"),
        "aruco_no_refinement": ArucoRaw(camera, cv2.aruco.CORNER_REFINE_NONE, "").detector,
        "aruco_apriltag_refinement": ArucoRaw(
            camera, cv2.aruco.CORNER_REFINE_APRILTAG, ""
        ).detector,
        "aruco_subpix_refinement": ArucoRaw(camera, cv2.aruco.CORNER_REFINE_SUBPIX, "").detector,
        "pbd_corrected": AprilTagDetector(),
        "pbd_corrected_and_refit": None,
    }
    gamma = image_model.gamma if image_model is not None else 1.0
    if gamma != 1.0:  # the refit on pixels read through the camera's inverse curve
        backends["pbd_corrected_and_refit_linearised"] = None
        lut = np.clip(np.rint(255.0 * (np.arange(256) / 255.0) ** gamma), 0, 255).astype(np.uint8)
    errs: dict[str, list] = {k: [] for k in backends}
    radial: dict[str, list] = {k: [] for k in backends}
    pbd_det = AprilTagDetector()
    for _ in range(n):
        rot = axis_angle([0, 0, 1], rng.uniform(-np.pi, np.pi)) @ axis_angle(
            rng.normal(size=3), rng.uniform(0.0, 0.6)
        )
        pose = transform(
            rot, [rng.uniform(-0.04, 0.04), rng.uniform(-0.04, 0.04), rng.uniform(0.2, 0.8)]
        ) @ transform(axis_angle([1, 0, 0], np.pi))
        tag = TagFace(3, TAG, pose)
        img = sim.render(
            SimScene(tags=[tag]), np.eye(4), twist(rng) if image_model is not None else None
        )
        truth = camera.project(tag_corners(tag) @ pose[:3, :3].T + pose[:3, 3])
        found: dict[str, np.ndarray] = {}
        d = backends["pupil_apriltags_raw"].detect(img)
        if d:
            found["pupil_apriltags_raw"] = np.asarray(d[0].corners)[[1, 0, 3, 2]]
        for key in ("aruco_no_refinement", "aruco_apriltag_refinement", "aruco_subpix_refinement"):
            c, ids, _ = backends[key].detectMarkers(img)
            if ids is not None:
                found[key] = c[0].reshape(4, 2).astype(float)
        d = pbd_det.detect(img)
        if d:
            found["pbd_corrected"] = d[0].corners
            found["pbd_corrected_and_refit"] = refine_corners(img, [d[0].corners], [8])[0][0]
            if gamma != 1.0:
                found["pbd_corrected_and_refit_linearised"] = refine_corners(
                    cv2.LUT(img, lut), [d[0].corners], [8]
                )[0][0]
        centre = truth.mean(axis=0)
        outward = (truth - centre) / np.linalg.norm(truth - centre, axis=1, keepdims=True)
        for key, corners in found.items():
            e = corners - truth
            errs[key].append(e)
            radial[key].append((e * outward).sum(axis=1))
    out = {}
    for key in backends:
        e = np.concatenate(errs[key]) if errs[key] else np.zeros((0, 2))
        r = np.concatenate(radial[key]) if radial[key] else np.zeros(0)
        out[key] = {
            "tags": len(errs[key]),
            "mean_offset_px": [round(float(v), 4) for v in e.mean(axis=0)] if len(e) else None,
            "mean_radial_px": round(float(r.mean()), 4) if len(r) else None,
            "rms_px": round(float(np.sqrt((e**2).sum(axis=1).mean())), 4) if len(e) else None,
        }
    return out


def first_look_scene(
    rng: np.random.Generator, camera: CameraModel, side_px: float
) -> tuple[SimScene, np.ndarray, set[int]]:
    """``FIRST_LOOK_TAGS`` free tags of ``side_px`` (frontal) on a 4 x 3 grid on the table,
    random ids, yaws and tilts up to 20°, seen from ``FIRST_LOOK_HEIGHT_M`` above; the ids
    whose whole tag (white ring included) is in the image."""
    size = side_px * FIRST_LOOK_HEIGHT_M / camera.fx
    half_w = FIRST_LOOK_HEIGHT_M * (camera.width / 2.0) / camera.fx
    half_h = FIRST_LOOK_HEIGHT_M * (camera.height / 2.0) / camera.fy
    ids = rng.choice(587, FIRST_LOOK_TAGS, replace=False)
    tags = []
    for k, tag_id in enumerate(ids):
        x = ((k % 4) - 1.5) / 4.0 * 2.0 * half_w * 0.85 + rng.uniform(-0.01, 0.01)
        y = ((k // 4) - 1.0) / 3.0 * 2.0 * half_h * 0.85 + rng.uniform(-0.01, 0.01)
        rot = axis_angle([0, 0, 1], rng.uniform(-np.pi, np.pi)) @ axis_angle(
            [*rng.normal(size=2), 0.0], rng.uniform(0.0, np.radians(20))
        )
        tags.append(TagFace(int(tag_id), size, transform(rot, (x, y, 0.0))))
    rot = (
        axis_angle([0, 0, 1], rng.uniform(-np.pi, np.pi))
        @ axis_angle([*rng.normal(size=2), 0.0], rng.uniform(0.0, np.radians(8)))
        @ axis_angle([1, 0, 0], np.pi)
    )
    world_T_camera = transform(rot, (0.0, 0.0, FIRST_LOOK_HEIGHT_M))
    cam_T_world = invert(world_T_camera)
    visible = set()
    for tag in tags:
        c_T_t = cam_T_world @ tag.object_T_tag
        ring = tag_corners(tag) * 10.0 / 8.0
        px = camera.project(ring @ c_T_t[:3, :3].T + c_T_t[:3, 3])
        if (
            px.min() >= 2.0
            and px[:, 0].max() <= camera.width - 3
            and px[:, 1].max() <= camera.height - 3
        ):
            visible.add(tag.tag_id)
    return SimScene(table=SimTable(), tags=tags), world_T_camera, visible


class WindowsOnly(QuadCandidates):
    """Candidates with aruco's decodes turned back into quads to search."""

    def find(self, gray):
        decoded, quads = super().find(gray)
        return [], quads + [d.corners for d in decoded]


def first_look_methods(camera: CameraModel) -> dict:
    """Each method: image → decoded ids, no priors, nothing carried between frames.

    ``pbd`` is the perceiver's detection (fast pass, candidate windows, edge refit:
    ``Perceiver.find_tags``), the work the peers do; ``pbd_with_poses`` adds the pose of
    every tag (``perceive``)."""
    table = TagTable([TagMount(i, TAG, f"tag#{i}", "tag") for i in range(587)])
    full = Perceiver(camera, table)
    fast_only = Perceiver(camera, table, candidate_search="never")
    # The design measured before this one: the tracking fast pass, and a full-resolution
    # window around every candidate, aruco's decodes included (nothing taken from aruco).
    windows_only = Perceiver(
        camera,
        table,
        candidates=WindowsOnly(),
        first_look_detector=AprilTagDetector(quad_decimate=1.5, quad_sigma=0.8),
    )

    def detect(p: Perceiver):
        return lambda img: {d.tag_id for d in p.find_tags(img)}

    def perceive(p: Perceiver):
        return lambda img: {d.tag_id for d in p.perceive(img, np.eye(4)).detections}

    def pupil(detector: SafeDetector):
        return lambda img: {int(d.tag_id) for d in detector.detect(img)}

    def aruco(refinement: int):
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = refinement
        det = cv2.aruco.ArucoDetector(
            cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11), params
        )

        def run_aruco(img):
            _, ids, _ = det.detectMarkers(img)
            return set() if ids is None else {int(i) for i in ids.ravel()}

        return run_aruco

    return {
        "pbd": detect(full),
        "pbd_with_poses": perceive(full),
        "pbd_fast_pass_only": detect(fast_only),
        "pbd_fast_pass_and_windows": detect(windows_only),
        "pupil_apriltags_full_resolution": pupil(
            SafeDetector(families="tag36h11", quad_decimate=1.0)
        ),
        "pupil_apriltags_defaults": pupil(SafeDetector(families="tag36h11")),
        "opencv_aruco_defaults": aruco(cv2.aruco.CORNER_REFINE_NONE),
        "opencv_aruco_apriltag_refine": aruco(cv2.aruco.CORNER_REFINE_APRILTAG),
    }


def first_look(rng: np.random.Generator, frames: int) -> dict:
    """Recall, false ids and ms per frame by tag size and condition, no priors (640x480).

    Frames are rendered once and every method reads the same frame in turn, so the
    times are side by side."""
    camera = CameraModel.ideal(640, 480, np.radians(60.0))
    methods = first_look_methods(camera)
    out: dict = {name: {} for name in methods}
    # Untimed: a process's first call loads the compiled kernels (see ``first_frame_ms``).
    warm, _, _ = first_look_scene(np.random.default_rng(0), camera, 30)
    for method in methods.values():
        method(
            SimCamera(camera).render(
                warm, transform(axis_angle([1, 0, 0], np.pi), (0.0, 0.0, FIRST_LOOK_HEIGHT_M))
            )
        )
    for cond_name, model in FIRST_LOOK_CONDITIONS.items():
        sim = SimCamera(camera, tag_supersample_px=1024, rng=rng, image_model=model)
        for side in FIRST_LOOK_PX:
            acc = {
                name: {"hits": 0, "visible": 0, "false": 0, "ms": [], "cpu_ms": []}
                for name in methods
            }
            for _ in range(frames):
                scene, pose, visible = first_look_scene(rng, camera, side)
                img = sim.render(scene, pose, twist(rng) if model is not None else None)
                present = {t.tag_id for t in scene.tags}
                for name, method in methods.items():
                    t0, c0 = time.perf_counter(), time.process_time()
                    got = method(img)
                    a = acc[name]
                    a["ms"].append((time.perf_counter() - t0) * 1e3)
                    a["cpu_ms"].append((time.process_time() - c0) * 1e3)
                    a["hits"] += len(got & visible)
                    a["visible"] += len(visible)
                    a["false"] += len(got - present)
            for name, a in acc.items():
                out[name].setdefault(cond_name, {})[f"{side}px"] = {
                    "recall": round(a["hits"] / max(a["visible"], 1), 4),
                    "tags_visible": a["visible"],
                    "false_ids": a["false"],
                    "ms_per_frame": round(float(np.median(a["ms"])), 3),
                    "ms_total": round(float(np.sum(a["ms"])), 2),
                    "cpu_ms_per_frame": round(float(np.median(a["cpu_ms"])), 3),
                    "cpu_ms_total": round(float(np.sum(a["cpu_ms"])), 2),
                }
    return out


def first_look_bar(fl: dict) -> dict:
    """pbd's first-look recall against full-resolution AprilTag on camera-like frames,
    every size from 16 px, and the time ratios over the same frames: wall time, and the
    process's CPU time (all its threads: OpenCV's aruco runs on two), which the other
    loads of a shared machine disturb much less."""
    ref, ours = fl["pupil_apriltags_full_resolution"], fl["pbd"]
    cells = [
        (c, s) for c in ("camera_like", "camera_like_video") for s in ours[c] if int(s[:-2]) >= 16
    ]
    recall_ok = all(ours[c][s]["recall"] >= ref[c][s]["recall"] for c, s in cells)

    def ratio(key: str) -> float:
        return sum(ours[c][s][key] for c, s in cells) / sum(ref[c][s][key] for c, s in cells)

    wall, cpu = ratio("ms_total"), ratio("cpu_ms_total")
    return {
        "recall_ge_full_resolution_apriltag": bool(recall_ok),
        "time_ratio_to_full_resolution_apriltag": round(wall, 3),
        "cpu_time_ratio_to_full_resolution_apriltag": round(cpu, 3),
        "time_ratio_le_0.6": bool(wall <= 0.6),
        "cpu_time_ratio_le_0.6": bool(cpu <= 0.6),
    }


def run(
    frames_per_scene: int,
    scenes: int,
    seed: int,
    only: str | None = None,
    real_images: Sequence[Path] = (),
) -> dict:
    real = perception_real.run([perception_real.IMAGES, *real_images])
    if only == "real":
        return {"real": real}
    rng = np.random.default_rng(seed)
    results: dict = {"real": real, "methods": {}}
    timing: dict = {}
    sizes = SIZES if only is None else {"640x480": SIZES["640x480"]}
    for size_name, (w, h, hfov) in sizes.items():
        camera = CameraModel.ideal(w, h, np.radians(hfov))
        methods = [
            PbdMethod(camera),
            PupilRaw(camera),
            PupilDefaults(camera),
            ArucoRaw(camera, cv2.aruco.CORNER_REFINE_NONE, "opencv_aruco"),
            ArucoRaw(camera, cv2.aruco.CORNER_REFINE_APRILTAG, "opencv_aruco_apriltag_refine"),
        ]
        for m in methods:
            results["methods"].setdefault(m.name, {})[size_name] = {}
            timing[(m.name, size_name)] = []
        for cond_name, degradation in CONDITIONS.items():
            sim = SimCamera(camera, tag_supersample_px=1024, rng=rng, **degradation)
            moving = "image_model" in degradation
            methods[0].set_condition(degradation)
            for distance in DISTANCES:
                acc = {
                    m.name: {
                        "t": [],
                        "r": [],
                        "hits": 0,
                        "visible": 0,
                        "flips": 0,
                        "flips_tracking": 0,
                        "tracking": 0,
                        "false": 0,
                    }
                    for m in methods
                }
                for _ in range(scenes):
                    scene, base = make_scene(rng, distance, hfov)
                    for m in methods:
                        m.reset()
                    pose = base
                    for f in range(frames_per_scene):
                        pose = jitter(rng, base)
                        img = sim.render(scene, pose, twist(rng) if moving else None)
                        cam_T_world = invert(pose)
                        truth = {
                            o.tags[0].tag_id: cam_T_world @ o.world_T_object @ TOP
                            for o in scene.objects
                        }
                        mirrors = {i: mirror_pose(camera, t) for i, t in truth.items()}
                        for m in methods:
                            t0, c0 = time.perf_counter(), time.process_time()
                            got = m.run(img, pose, float(f))
                            timing[(m.name, size_name)].append(
                                (cond_name, f, time.perf_counter() - t0, time.process_time() - c0)
                            )
                            a = acc[m.name]
                            a["false"] += sum(1 for i in got if i not in truth)
                            for tag_id, c_T_tag in truth.items():
                                a["visible"] += 1
                                if tag_id not in got:
                                    continue
                                a["hits"] += 1
                                est = got[tag_id]
                                a["t"].append(np.linalg.norm(est[:3, 3] - c_T_tag[:3, 3]) * 1e3)
                                rot = np.degrees(rotation_angle(est[:3, :3], c_T_tag[:3, :3]))
                                a["r"].append(rot)
                                flip = is_flipped(est, c_T_tag, mirrors[tag_id])
                                a["flips"] += flip
                                if f > 0:
                                    a["tracking"] += 1
                                    a["flips_tracking"] += flip
                for m in methods:
                    a = acc[m.name]
                    t = np.array(a["t"]) if a["t"] else np.array([np.nan])
                    r = np.array(a["r"]) if a["r"] else np.array([np.nan])
                    results["methods"][m.name][size_name].setdefault(cond_name, {})[
                        f"{distance:.1f}m"
                    ] = {
                        "translation_error_mm_median": round(float(np.median(t)), 4),
                        "translation_error_mm_p95": round(float(np.percentile(t, 95)), 4),
                        "rotation_error_deg_median": round(float(np.median(r)), 4),
                        "recall": round(a["hits"] / max(a["visible"], 1), 4),
                        "flip_rate": round(a["flips"] / max(a["hits"], 1), 4),
                        "flip_rate_tracking": round(a["flips_tracking"] / max(a["tracking"], 1), 4),
                        "false_ids": a["false"],
                        "tags": a["hits"],
                    }
        for m in methods:
            rows = timing[(m.name, size_name)]

            def median_ms(keep, rows=rows, cpu=False) -> float:
                return round(
                    float(np.median([ct if cpu else dt for c, f, dt, ct in rows if keep(c, f)]))
                    * 1e3,
                    3,
                )

            ts = np.array([dt for c, f, dt, _ in rows if c in ("clean", "degraded")]) * 1e3
            entry = results["methods"][m.name][size_name]
            # Clean and degraded frames, as before the camera-like condition was added.
            entry["ms_per_frame"] = round(float(np.median(ts)), 3)
            entry["ms_per_frame_p99"] = round(float(np.percentile(ts, 99)), 3)
            entry["ms_per_frame_by_condition"] = {
                c: median_ms(lambda cc, f, c=c: cc == c) for c in CONDITIONS
            }
            # From a scene's second frame on: the pipeline has its memory's priors.
            entry["ms_per_frame_with_priors"] = median_ms(lambda c, f: f > 0)
            # The same frames' CPU time (process time, all threads): what a loaded machine
            # disturbs least.
            entry["cpu_ms_per_frame_with_priors"] = median_ms(lambda c, f: f > 0, cpu=True)
            entry["ms_per_frame_first_look"] = median_ms(lambda c, f: f == 0)
            if isinstance(m, PbdMethod):
                entry["first_frame_ms"] = round(m.warmup_ms, 1)
                entry["stage_ms_median"] = {
                    stage: round(float(np.median([f[stage] for f in m.stage_ms])), 3)
                    for stage in m.stage_ms[0]
                }
    if only is not None:
        return results
    cam = CameraModel.ideal(640, 480, np.radians(60.0))
    results["corner_offsets_640x480"] = corner_offsets(cam, rng, 40)
    results["corner_offsets_640x480_camera_like"] = corner_offsets(cam, rng, 40, CAMERA_LIKE)
    results["first_look_640x480"] = first_look(rng, FIRST_LOOK_FRAMES)
    results["sim_render_ms"] = render_times(rng)
    results["sim_depth_render_ms"] = render_times(rng, depth=True)
    return results


def render_times(rng: np.random.Generator, n: int = 20, depth: bool = False) -> dict:
    """Median time of one render with the sim defaults (what a sim Perceive pays); with
    ``depth``, of its depth render (what a camera with ``depth: true`` adds)."""
    out = {}
    for size_name, (w, h, hfov) in SIZES.items():
        camera = CameraModel.ideal(w, h, np.radians(hfov))
        sim = SimCamera(camera)
        per_distance = {}
        for distance in DISTANCES:
            scene, pose = make_scene(rng, distance, hfov)
            ts = []
            for _ in range(n):
                t0 = time.perf_counter()
                (sim.render_depth if depth else sim.render)(scene, pose)
                ts.append(time.perf_counter() - t0)
            per_distance[f"{distance:.1f}m"] = round(float(np.median(ts)) * 1e3, 3)
        out[size_name] = per_distance
    return out


def _false_ids(method: dict) -> int:
    return sum(
        cell["false_ids"]
        for size in method.values()
        for cond in CONDITIONS
        for cell in size[cond].values()
    )


def bars(results: dict) -> dict:
    if "methods" not in results:
        return {"real": results["real"]["bars"]}
    pbd = results["methods"]["pbd"]["640x480"]
    clean = pbd["clean"]
    worst_flip = max(
        s[c]["1.0m"]["flip_rate_tracking"]
        for s in results["methods"]["pbd"].values()
        for c in CONDITIONS
    )
    out = {
        "ms_per_frame_640x480_le_6": bool(pbd["ms_per_frame"] <= 6.0),
        "ms_per_frame_with_priors_640x480_le_6": bool(pbd["ms_per_frame_with_priors"] <= 6.0),
        "translation_median_0.5m_le_0.3mm": bool(
            clean["0.5m"]["translation_error_mm_median"] <= 0.3
        ),
        "translation_median_1.0m_le_1mm": bool(clean["1.0m"]["translation_error_mm_median"] <= 1.0),
        "flip_rate_tracking_1.0m_le_1pct": bool(worst_flip <= 0.01),
        "no_false_ids_pbd": _false_ids(results["methods"]["pbd"]) == 0,
        "false_ids_per_method": {k: _false_ids(v) for k, v in results["methods"].items()},
    }
    if "first_look_640x480" in results:
        out["first_look"] = first_look_bar(results["first_look_640x480"])
    out["real"] = results["real"]["bars"]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--scenes", type=int, default=6, help="scenes per configuration")
    parser.add_argument("--frames", type=int, default=5, help="frames per scene")
    parser.add_argument("--seed", type=int, default=2026)
    parser.add_argument(
        "--only",
        choices=("priors", "real"),
        help="quick mode: only the 640x480 tracking frames, or only the real photographs",
    )
    parser.add_argument(
        "--images",
        type=Path,
        action="append",
        default=[],
        help="another folder of real photographs with a sets.json (see perception_real.py)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        help="results file (default benchmarks/results/perception.json; none with --only)",
    )
    args = parser.parse_args()
    if args.out is None and args.only is None:
        args.out = Path(__file__).parent / "results" / "perception.json"
    t0 = time.perf_counter()
    results = run(args.frames, args.scenes, args.seed, args.only, args.images)
    doc = {
        "benchmark": "perception",
        "python": platform.python_version(),
        "opencv": cv2.__version__,
        "pupil_apriltags": getattr(pupil_apriltags, "__version__", "unknown"),
        "numba": numba.__version__,
        "config": {
            "scenes": args.scenes,
            "frames_per_scene": args.frames,
            "seed": args.seed,
            "only": args.only,
            "tag_size_m": TAG,
            "tags_per_frame": len(IDS),
            "distances_m": list(DISTANCES),
            "conditions": {
                k: {
                    n: dataclasses.asdict(v) if isinstance(v, ImageModel) else v
                    for n, v in c.items()
                }
                for k, c in CONDITIONS.items()
            },
            "first_look": {
                "tag_sides_px": list(FIRST_LOOK_PX),
                "tags_per_frame": FIRST_LOOK_TAGS,
                "frames": FIRST_LOOK_FRAMES,
                "height_m": FIRST_LOOK_HEIGHT_M,
                "conditions": {
                    k: dataclasses.asdict(v) if v else {} for k, v in FIRST_LOOK_CONDITIONS.items()
                },
            },
            "speed_sigma_m_s_rad_s": list(SPEED_SIGMA),
            "sizes": {k: {"hfov_deg": v[2]} for k, v in SIZES.items()},
            "flip_min_gap_deg": FLIP_MIN_GAP_DEG,
        },
        **results,
        "bars": bars(results),
        "wall_s": round(time.perf_counter() - t0, 1),
    }
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(doc, indent=2) + "\n")
    if args.json:
        print(json.dumps(doc))
    else:
        for name, sizes in doc.get("methods", {}).items():
            for size, entry in sizes.items():
                print(f"{name:30s} {size:9s} {entry['ms_per_frame']:7.2f} ms/frame")
        print(json.dumps(doc["bars"], indent=2))


if __name__ == "__main__":
    main()
