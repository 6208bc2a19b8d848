"""Hand-eye pose pairs: one flange pose and the board's pose in one camera image.

A pair is what :func:`~pbd.perception.handeye.solve_hand_eye` needs per arm pose. Pairs
come from a cell the arm drives (:mod:`pbd.cell.handeye`) or from a folder recorded
earlier, by pbd or by another tool, so a mount can be re-solved without the robot:

``DIR/pairs.json``::

    {"kind": "hand_eye_pairs",
     "pairs": [{"image": "000.png",
                "base_T_flange": {"position": {"x": .., "y": .., "z": ..},
                                  "orientation": {"x": .., "y": .., "z": .., "w": ..}}},
               ...]}

``base_T_flange`` is the pose (robot base frame) of the frame the camera is mounted on,
read from the arm when the image was taken; images are paths relative to ``DIR``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from pbd.files import write_atomic
from pbd.geometry import Matrix, matrix_to_quat, quat_to_matrix, transform
from pbd.perception.board import AprilGrid
from pbd.perception.calibration import (
    MIN_TAGS_PER_VIEW,
    CalibrationFailed,
    board_pose,
    find_board,
)
from pbd.perception.camera import CameraModel
from pbd.perception.detector import AprilTagDetector

PAIRS_FILE = "pairs.json"
MAX_VIEW_RMS_PX = 0.5
"""A view whose board corners miss their fit by more is blurred or misread: skipped."""


class PairsError(ValueError):
    """A pairs folder that cannot be read; the message names the file and the entry."""


@dataclass(frozen=True)
class PosePair:
    """One arm pose and the board as the camera saw it from there."""

    name: str
    base_T_flange: Matrix
    camera_T_board: Matrix
    rms_px: float
    tags: int


@dataclass(frozen=True)
class RecordedView:
    """An image and the flange pose it was taken at (before the board is looked for)."""

    name: str
    image: np.ndarray
    base_T_flange: Matrix


def pair_from_view(
    view: RecordedView,
    board: AprilGrid,
    camera: CameraModel,
    detector: AprilTagDetector | None = None,
) -> PosePair | str:
    """The view's pair, or why it is skipped (too few tags, a poor fit)."""
    found = find_board(view.image, board, view.name, detector)
    if len(found.tag_ids) < MIN_TAGS_PER_VIEW:
        return f"{len(found.tag_ids)} board tag(s) seen, need {MIN_TAGS_PER_VIEW}"
    try:
        camera_T_board, rms = board_pose(found, camera)
    except CalibrationFailed as exc:
        return str(exc)
    if rms > MAX_VIEW_RMS_PX:
        return f"board corners fit to {rms:.2f} px RMS, above {MAX_VIEW_RMS_PX} px"
    return PosePair(view.name, view.base_T_flange, camera_T_board, rms, len(found.tag_ids))


def save_views(folder: Path, views: list[RecordedView]) -> Path:
    """Write ``views`` as a pairs folder (PNG images and ``pairs.json``)."""
    folder.mkdir(parents=True, exist_ok=True)
    entries = []
    for v in views:
        image = f"{v.name}.png"
        ok, png = cv2.imencode(".png", v.image)
        if not ok:
            raise PairsError(f"{folder / image}: OpenCV could not encode the image")
        write_atomic(folder / image, png.tobytes())
        entries.append({"image": image, "base_T_flange": _pose_json(v.base_T_flange)})
    doc = {"kind": "hand_eye_pairs", "pairs": entries}
    write_atomic(folder / PAIRS_FILE, json.dumps(doc, indent=2) + "\n")
    return folder / PAIRS_FILE


def load_views(folder: Path) -> list[RecordedView]:
    """The views of a pairs folder; every problem of its ``pairs.json`` at once."""
    path = folder / PAIRS_FILE
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise PairsError(f"{path}: no such file (a pairs folder holds {PAIRS_FILE})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise PairsError(f"{path}: cannot be read: {exc}") from None
    except json.JSONDecodeError as exc:
        raise PairsError(f"{path}:{exc.lineno}:{exc.colno}: not JSON: {exc.msg}") from None
    entries = doc.get("pairs") if isinstance(doc, dict) else None
    if not isinstance(entries, list):
        raise PairsError(f"{path}: /pairs: expected a list of pairs, found {_kind(entries)}")
    problems, views = [], []
    for k, entry in enumerate(entries):
        at = f"{path}: /pairs/{k}"
        if not isinstance(entry, dict):
            problems.append(f"{at}: expected an object, found {_kind(entry)}")
            continue
        image = entry.get("image")
        if not isinstance(image, str) or not image:
            problems.append(f"{at}/image: expected an image path, found {_kind(image)}")
            continue
        try:
            pose = _pose_of(entry.get("base_T_flange"))
        except ValueError as exc:
            problems.append(f"{at}/base_T_flange{exc}")
            continue
        gray = cv2.imread(str(folder / image), cv2.IMREAD_GRAYSCALE)
        if gray is None:
            problems.append(f"{at}/image: {folder / image} is not an image OpenCV can read")
            continue
        views.append(RecordedView(Path(image).stem, gray, pose))
    if problems:
        raise PairsError("\n".join(problems))
    return views


def _pose_json(pose: Matrix) -> dict:
    x, y, z, w = matrix_to_quat(pose[:3, :3])
    p = pose[:3, 3]
    return {
        "position": {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])},
        "orientation": {"x": float(x), "y": float(y), "z": float(z), "w": float(w)},
    }


def _pose_of(raw: object) -> Matrix:
    """A pose from its named fields; ValueError('/pointer: what is wrong')."""
    if not isinstance(raw, dict):
        raise ValueError(f": expected a pose object, found {_kind(raw)}")
    values = {}
    for part, keys in (("position", "xyz"), ("orientation", "xyzw")):
        block = raw.get(part)
        if not isinstance(block, dict):
            raise ValueError(f"/{part}: expected an object, found {_kind(block)}")
        for key in keys:
            v = block.get(key)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"/{part}/{key}: expected a number, found {_kind(v)}")
            values[part, key] = float(v)
    q = np.array([values["orientation", k] for k in "xyzw"])
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > 1e-3:
        raise ValueError(f"/orientation: expected a unit quaternion, found norm {norm:.6f}")
    position = [values["position", k] for k in "xyz"]
    return transform(quat_to_matrix(*(q / norm)), position)


def _kind(value: object) -> str:
    if value is None:
        return "nothing"
    if isinstance(value, str):
        return f"the string {value!r}"
    return type(value).__name__
