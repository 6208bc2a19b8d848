"""Hand-eye calibration of the in-hand camera: ``flange_T_camera`` from AX = XB.

The arm holds the camera and moves it to poses from which it sees a board that stays
put. Each pose gives a pair: the flange pose in the robot base (forward kinematics,
``base_T_flange``) and the board's pose in the camera (``camera_T_board``, from the
board's corners, :func:`~pbd.perception.calibration.board_pose`). The unknown mount
``X = flange_T_camera`` makes the board's pose in the base the same for every pair:
``base_T_board = base_T_flange_i @ X @ camera_T_board_i``.

OpenCV's ``calibrateHandEye`` offers five solvers (Tsai, Park, Horaud, Andreff,
Daniilidis) that weigh rotation and translation differently; each is run and the one
whose mount makes the board stand most still is kept. The residual is that stillness:
the RMS distance between where each pair puts the board's corners and where their
consensus pose puts them (mm; rotation and translation in one figure), with the
board's rotation and translation spread reported beside it.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np

from pbd.geometry import Matrix, invert, rotation_angle, transform

METHODS = {
    "tsai": cv2.CALIB_HAND_EYE_TSAI,
    "park": cv2.CALIB_HAND_EYE_PARK,
    "horaud": cv2.CALIB_HAND_EYE_HORAUD,
    "andreff": cv2.CALIB_HAND_EYE_ANDREFF,
    "daniilidis": cv2.CALIB_HAND_EYE_DANIILIDIS,
}
MIN_PAIRS = 3
#: The two rotations between poses must turn about axes at least this far apart, or the
#: mount's rotation about the common axis is not observable.
MIN_AXIS_SPREAD_DEG = 10.0


class HandEyeFailed(ValueError):
    """The pairs cannot determine the mount; the message says what to change."""


@dataclass(frozen=True)
class MethodResult:
    """One solver's mount and how still it makes the board."""

    flange_T_camera: Matrix
    residual_mm: float  # RMS of the board's corners about their consensus (see module doc)
    translation_spread_mm: float
    rotation_spread_deg: float


@dataclass(frozen=True)
class HandEyeResult:
    """The kept mount, with every solver's figures for comparison."""

    flange_T_camera: Matrix
    method: str
    residual_mm: float
    translation_spread_mm: float
    rotation_spread_deg: float
    base_T_board: Matrix  # the board's consensus pose in the robot base
    pairs: int
    methods: dict[str, MethodResult] = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {
            "method": self.method,
            "pairs": self.pairs,
            "residual_mm": round(self.residual_mm, 4),
            "translation_spread_mm": round(self.translation_spread_mm, 4),
            "rotation_spread_deg": round(self.rotation_spread_deg, 4),
            "flange_T_camera": np.round(self.flange_T_camera, 8).tolist(),
            "methods": {
                k: {
                    "residual_mm": round(m.residual_mm, 4),
                    "translation_spread_mm": round(m.translation_spread_mm, 4),
                    "rotation_spread_deg": round(m.rotation_spread_deg, 4),
                }
                for k, m in self.methods.items()
            },
        }


def solve_hand_eye(
    base_T_flange: Sequence[Matrix],
    camera_T_board: Sequence[Matrix],
    *,
    board_points: np.ndarray | None = None,
    methods: Sequence[str] = tuple(METHODS),
) -> HandEyeResult:
    """``flange_T_camera`` from pose pairs, the best of ``methods`` by residual.

    ``board_points`` (N, 3) in the board frame are what the residual measures (default: a
    20 cm square, about an A4 board); pass the board's own corners for its true size."""
    if len(base_T_flange) != len(camera_T_board):
        raise ValueError(
            f"{len(base_T_flange)} flange poses but {len(camera_T_board)} board "
            "poses: one of each per pair"
        )
    unknown = set(methods) - set(METHODS)
    if unknown or not methods:
        raise ValueError(f"methods must be among {sorted(METHODS)}, got {sorted(unknown)}")
    flanges = [np.asarray(p, dtype=float) for p in base_T_flange]
    boards = [np.asarray(p, dtype=float) for p in camera_T_board]
    if len(flanges) < MIN_PAIRS:
        raise HandEyeFailed(f"{len(flanges)} pose pair(s), need at least {MIN_PAIRS}")
    _check_rotation_spread(flanges)
    points = (
        np.asarray(board_points, dtype=float)
        if board_points is not None
        else np.array([[x, y, 0.0] for x in (-0.1, 0.1) for y in (-0.1, 0.1)])
    )
    results = {}
    for name in methods:
        r, t = cv2.calibrateHandEye(
            [p[:3, :3] for p in flanges],
            [p[:3, 3] for p in flanges],
            [p[:3, :3] for p in boards],
            [p[:3, 3] for p in boards],
            method=METHODS[name],
        )
        mount = transform(np.asarray(r), np.ravel(t))
        if not np.all(np.isfinite(mount)):
            continue
        results[name] = _score(mount, flanges, boards, points)
    if not results:
        raise HandEyeFailed("no solver produced a finite mount from these pairs")
    best = min(results, key=lambda k: results[k].residual_mm)
    chosen = results[best]
    consensus = _mean_pose(
        [f @ chosen.flange_T_camera @ b for f, b in zip(flanges, boards, strict=True)]
    )
    return HandEyeResult(
        chosen.flange_T_camera,
        best,
        chosen.residual_mm,
        chosen.translation_spread_mm,
        chosen.rotation_spread_deg,
        consensus,
        len(flanges),
        results,
    )


def _score(
    mount: Matrix, flanges: list[Matrix], boards: list[Matrix], points: np.ndarray
) -> MethodResult:
    placed = [f @ mount @ b for f, b in zip(flanges, boards, strict=True)]
    mean = _mean_pose(placed)
    ref = points @ mean[:3, :3].T + mean[:3, 3]
    sq = [float(((points @ p[:3, :3].T + p[:3, 3] - ref) ** 2).sum(axis=1).mean()) for p in placed]
    trans = [float(np.linalg.norm(p[:3, 3] - mean[:3, 3])) for p in placed]
    rot = [rotation_angle(p[:3, :3], mean[:3, :3]) for p in placed]
    return MethodResult(
        mount,
        math.sqrt(float(np.mean(sq))) * 1e3,
        math.sqrt(float(np.mean(np.square(trans)))) * 1e3,
        math.degrees(math.sqrt(float(np.mean(np.square(rot))))),
    )


def _mean_pose(poses: Sequence[Matrix]) -> Matrix:
    """Chordal mean: the rotation nearest the sum of the rotations, the mean translation."""
    u, _, vt = np.linalg.svd(sum(p[:3, :3] for p in poses))
    r = u @ vt
    if np.linalg.det(r) < 0.0:
        r = u @ np.diag([1.0, 1.0, -1.0]) @ vt
    return transform(r, np.mean([p[:3, 3] for p in poses], axis=0))


def _check_rotation_spread(flanges: list[Matrix]) -> None:
    """Refuse pairs whose relative rotations all turn about (nearly) one axis."""
    axes = []
    for a, b in itertools.pairwise(flanges):
        rvec = cv2.Rodrigues((invert(a) @ b)[:3, :3])[0].ravel()
        if np.linalg.norm(rvec) > math.radians(2.0):
            axes.append(rvec / np.linalg.norm(rvec))
    spread = max(
        (
            math.degrees(math.acos(min(abs(float(p @ q)), 1.0)))
            for i, p in enumerate(axes)
            for q in axes[i + 1 :]
        ),
        default=0.0,
    )
    if spread < MIN_AXIS_SPREAD_DEG:
        raise HandEyeFailed(
            f"the flange turns about nearly one axis between poses (axes at most "
            f"{spread:.1f}° apart, need {MIN_AXIS_SPREAD_DEG:.0f}°): tilt the "
            "camera about different axes"
        )
