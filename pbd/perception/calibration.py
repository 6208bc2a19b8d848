"""Camera intrinsics and distortion from images of a board: pbd's AprilGrid
(:mod:`.board`), a chessboard or a ChArUco board (:mod:`.boards`).

An AprilGrid's tags are found at full resolution (the library's quad search, no
decimation: calibration is offline, so recall beats speed), their corners refitted to
the edges (:mod:`.refine`) and matched to the board's points; a chessboard's and a
ChArUco board's corners come from OpenCV's own detectors. OpenCV's ``calibrateCamera``
then solves intrinsics, distortion and one board pose per view.

Before a result is believed it is checked:

* **reprojection error** — RMS over all corners, and per view (a view far above the rest
  is reported: a blurred frame or a bent board);
* **coverage** — the image is cut into a ``grid`` x ``grid`` mesh and every cell must hold
  detected corners from some view (distortion is only measured where there were points),
  and the views must tilt the board (a board always seen square-on leaves the focal
  length and the distance confounded).

:func:`write_calibration` writes the result as the ROS ``camera_info`` YAML that
:func:`~pbd.perception.camera.load_camera` reads, atomically (a temporary file renamed
over the target), so a reader never sees half a file.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from pbd.files import write_atomic
from pbd.geometry import Matrix, transform
from pbd.perception.board import AprilGrid
from pbd.perception.boards import BoardView, CalibrationBoard
from pbd.perception.camera import CameraModel
from pbd.perception.detector import AprilTagDetector, as_gray
from pbd.perception.refine import REFUSED, refine_corners
from pbd.perception.sim_camera import TAG_DICTIONARIES

MODELS = {"plumb_bob": 0, "rational_polynomial": cv2.CALIB_RATIONAL_MODEL}
MIN_TAGS_PER_VIEW = 4
MIN_VIEWS = 3
#: Any board pbd calibrates with.
Board = AprilGrid | CalibrationBoard


class CalibrationFailed(ValueError):
    """Too little (or too poor) evidence to believe a calibration; the message says why."""


@dataclass(frozen=True)
class Coverage:
    """Where in the image the views put corners, and how much they tilted the board."""

    grid: int
    cells_covered: int
    empty_cells: tuple[tuple[int, int], ...]  # (row, col) of the mesh, row 0 at the top
    max_tilt_deg: float

    @property
    def fraction(self) -> float:
        return self.cells_covered / (self.grid * self.grid)


@dataclass(frozen=True)
class CameraCalibration:
    """A solved camera with the evidence for it."""

    camera: CameraModel
    distortion_model: str
    rms_px: float
    per_view_rms_px: dict[str, float]
    coverage: Coverage
    views_used: tuple[str, ...]
    views_skipped: dict[str, str] = field(default_factory=dict)  # name → why
    board: Board = field(default_factory=AprilGrid)

    def problems(
        self, *, min_coverage: float = 0.8, min_tilt_deg: float = 20.0, max_rms_px: float = 1.0
    ) -> list[str]:
        """What makes this calibration untrustworthy (empty when it is fine)."""
        out = []
        cov = self.coverage
        if cov.fraction < min_coverage:
            names = ", ".join(_cell_name(r, c, cov.grid) for r, c in cov.empty_cells)
            out.append(
                f"corners cover {cov.cells_covered} of {cov.grid * cov.grid} image "
                f"regions ({cov.fraction:.0%}, need {min_coverage:.0%}); take views with "
                f"the board in: {names}"
            )
        if cov.max_tilt_deg < min_tilt_deg:
            out.append(
                f"the board is never tilted more than {cov.max_tilt_deg:.0f}° to the "
                f"camera (need {min_tilt_deg:.0f}°): take views at an angle"
            )
        if self.rms_px > max_rms_px:
            out.append(f"reprojection error {self.rms_px:.3f} px is above {max_rms_px} px")
        return out

    def to_dict(self) -> dict:
        c = self.camera
        return {
            "image_width": c.width,
            "image_height": c.height,
            "fx": c.fx,
            "fy": c.fy,
            "cx": c.cx,
            "cy": c.cy,
            "distortion_model": self.distortion_model,
            "distortion": list(c.distortion),
            "reprojection_error_px": round(self.rms_px, 4),
            "per_view_reprojection_error_px": {
                k: round(v, 4) for k, v in self.per_view_rms_px.items()
            },
            "coverage": {
                "grid": self.coverage.grid,
                "fraction": round(self.coverage.fraction, 3),
                "empty_cells": [list(rc) for rc in self.coverage.empty_cells],
                "max_tilt_deg": round(self.coverage.max_tilt_deg, 1),
            },
            "views_used": list(self.views_used),
            "views_skipped": dict(self.views_skipped),
            "board": self.board.describe(),
        }


def min_points(board: Board) -> int:
    """The fewest points a view of ``board`` needs to count (an AprilGrid: four tags)."""
    return 4 * MIN_TAGS_PER_VIEW if isinstance(board, AprilGrid) else board.min_points


def find_board(
    gray: np.ndarray, board: Board, name: str = "", detector: AprilTagDetector | None = None
) -> BoardView:
    """The board's points in one image: an AprilGrid's tag corners (refitted; tags the
    refit refuses are left out), a chessboard's or ChArUco board's corners as OpenCV's
    detector gives them."""
    if not isinstance(board, AprilGrid):
        return board.find(gray, name)
    img = as_gray(gray)
    det = detector if detector is not None else AprilTagDetector((board.family,))
    found = [d for d in det.detect(img) if d.family == board.family and d.tag_id in board.ids]
    counts: dict[int, int] = {}
    for d in found:
        counts[d.tag_id] = counts.get(d.tag_id, 0) + 1
    found = [d for d in found if counts[d.tag_id] == 1]  # an id twice: a misread, skip both
    cells = TAG_DICTIONARIES[board.family][1] + 2
    corners, status = refine_corners(img, [d.corners for d in found], [cells] * len(found))
    obj, pix, ids = [], [], []
    for d, c, st in zip(found, corners, status, strict=True):
        if st == REFUSED:
            continue
        obj.append(board.object_points(d.tag_id))
        pix.append(c)
        ids.append(d.tag_id)
    if not obj:
        return BoardView.empty(name)
    return BoardView(name, np.vstack(obj), np.vstack(pix), tuple(ids))


def calibrate(
    views: Sequence[BoardView],
    image_size: tuple[int, int],
    board: Board,
    *,
    distortion_model: str = "plumb_bob",
    grid: int = 4,
) -> CameraCalibration:
    """Intrinsics and distortion from the views (``image_size`` = width, height)."""
    if distortion_model not in MODELS:
        raise ValueError(
            f"distortion model must be one of {sorted(MODELS)}, got {distortion_model!r}"
        )
    need = min_points(board)
    used = [v for v in views if len(v.object_points) >= need]
    skipped = {
        v.name: f"{len(v.object_points)} board point(s) found, need {need}"
        for v in views
        if len(v.object_points) < need
    }
    if len(used) < MIN_VIEWS:
        raise CalibrationFailed(
            f"the board was found in {len(used)} image(s), need at least "
            f"{MIN_VIEWS} (with {need}+ points each)"
        )
    w, h = image_size
    obj = [v.object_points.astype(np.float32) for v in used]
    pix = [v.image_points.astype(np.float32).reshape(-1, 1, 2) for v in used]
    rms, k, dist, rvecs, tvecs = cv2.calibrateCamera(
        obj,
        pix,
        (w, h),
        None,
        None,
        flags=MODELS[distortion_model],
        criteria=(cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-12),
    )
    dist = np.ravel(dist)
    per_view = {}
    tilts = []
    for v, o, p, r, t in zip(used, obj, pix, rvecs, tvecs, strict=True):
        proj, _ = cv2.projectPoints(o, r, t, k, dist)
        per_view[v.name] = float(np.sqrt(((proj - p) ** 2).sum(axis=2).mean()))
        normal = cv2.Rodrigues(r)[0][:, 2]
        tilts.append(math.degrees(math.acos(min(abs(float(normal[2])), 1.0))))
    camera = CameraModel(
        w,
        h,
        float(k[0, 0]),
        float(k[1, 1]),
        float(k[0, 2]),
        float(k[1, 2]),
        tuple(float(x) for x in dist),
    )
    return CameraCalibration(
        camera,
        distortion_model,
        float(rms),
        per_view,
        coverage(used, image_size, grid, max(tilts)),
        tuple(v.name for v in used),
        skipped,
        board,
    )


@dataclass(frozen=True)
class Progress:
    """Where a live collection stands after a view was taken."""

    frames: int  # frames read so far
    image_size: tuple[int, int]  # width, height
    view: BoardView  # the view just taken
    views: int  # views taken so far
    coverage: Coverage  # of the views so far (tilt from the running calibration, else 0)
    rms_px: float | None  # the running calibration's error, once there are MIN_VIEWS


def collect_views(
    frames: Iterable[np.ndarray],
    board: Board,
    *,
    max_views: int,
    grid: int = 4,
    min_novelty: float = 0.05,
    on_view: Callable[[Progress], None] | None = None,
) -> tuple[list[BoardView], tuple[int, int] | None]:
    """Views of ``board`` from a stream of frames, and the frames' size (None if none).

    A frame is taken when the board is found with enough points and seen elsewhere in
    the image, or at another size, than in every view taken so far (its points' centre,
    width and height differ by ``min_novelty`` of the image diagonal): a camera held
    still gives one view, not a hundred of the same. After each view the running
    calibration's coverage and error go to ``on_view``, so a person moving the board
    sees what is still missing."""
    views: list[BoardView] = []
    seen: list[np.ndarray] = []
    size = None
    need = min_points(board)
    for n, frame in enumerate(frames, start=1):
        gray = as_gray(frame)
        shape = (gray.shape[1], gray.shape[0])
        if size is not None and shape != size:
            raise CalibrationFailed(
                f"frame {n} is {shape[0]}x{shape[1]}, the first was {size[0]}x{size[1]}"
            )
        size = shape
        view = find_board(gray, board, f"frame {n}")
        if len(view.object_points) < need:
            continue
        lo, hi = view.image_points.min(axis=0), view.image_points.max(axis=0)
        summary = np.concatenate(((lo + hi) / 2.0, hi - lo)) / math.hypot(*size)
        if seen and min(float(np.abs(summary - s).max()) for s in seen) < min_novelty:
            continue
        views.append(view)
        seen.append(summary)
        if on_view is not None:
            rms, tilt = None, 0.0
            if len(views) >= MIN_VIEWS:
                running = calibrate(views, size, board, grid=grid)
                rms, tilt = running.rms_px, running.coverage.max_tilt_deg
            on_view(Progress(n, size, view, len(views), coverage(views, size, grid, tilt), rms))
        if len(views) >= max_views:
            break
    return views, size


def coverage(
    views: Sequence[BoardView], image_size: tuple[int, int], grid: int, max_tilt_deg: float
) -> Coverage:
    """Which of the ``grid`` x ``grid`` image regions hold a detected corner."""
    w, h = image_size
    hit = np.zeros((grid, grid), bool)
    for v in views:
        cols = np.clip((v.image_points[:, 0] + 0.5) * grid / w, 0, grid - 1).astype(int)
        rows = np.clip((v.image_points[:, 1] + 0.5) * grid / h, 0, grid - 1).astype(int)
        hit[rows, cols] = True
    empty = tuple((int(r), int(c)) for r, c in zip(*np.nonzero(~hit), strict=True))
    return Coverage(grid, int(hit.sum()), empty, max_tilt_deg)


def _cell_name(row: int, col: int, grid: int) -> str:
    vertical = ("top", "upper middle", "lower middle", "bottom") if grid == 4 else None
    horizontal = ("left", "centre-left", "centre-right", "right") if grid == 4 else None
    if vertical is None or horizontal is None:
        return f"row {row} col {col}"
    return f"{vertical[row]} {horizontal[col]}"


def calibration_yaml(
    cal: CameraCalibration, camera_name: str = "camera", provenance: str = ""
) -> str:
    """ROS ``camera_info`` YAML (what ``camera_calibration`` writes and ``load_camera`` reads),
    with the evidence as comments and extra keys."""
    c = cal.camera
    d = list(c.distortion)

    def row(values: Sequence[float]) -> str:
        return "[" + ", ".join(f"{v:.10g}" for v in values) + "]"

    k = [c.fx, 0.0, c.cx, 0.0, c.fy, c.cy, 0.0, 0.0, 1.0]
    p = [c.fx, 0.0, c.cx, 0.0, 0.0, c.fy, c.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    lines = [
        f"# pbd calibrate camera: {cal.board.describe()}",
        f"# {len(cal.views_used)} views, reprojection error {cal.rms_px:.4f} px RMS, "
        f"coverage {cal.coverage.fraction:.0%} of a {cal.coverage.grid}x{cal.coverage.grid} "
        f"mesh, board tilted up to {cal.coverage.max_tilt_deg:.0f} deg",
    ]
    if provenance:
        lines.append(f"# {provenance}")
    lines += [
        f"image_width: {c.width}",
        f"image_height: {c.height}",
        f"camera_name: {camera_name}",
        "camera_matrix:",
        "  rows: 3",
        "  cols: 3",
        f"  data: {row(k)}",
        f"distortion_model: {cal.distortion_model}",
        "distortion_coefficients:",
        "  rows: 1",
        f"  cols: {len(d)}",
        f"  data: {row(d)}",
        "rectification_matrix:",
        "  rows: 3",
        "  cols: 3",
        f"  data: {row([1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0])}",
        "projection_matrix:",
        "  rows: 3",
        "  cols: 4",
        f"  data: {row(p)}",
        f"reprojection_error_px: {cal.rms_px:.6g}",
    ]
    return "\n".join(lines) + "\n"


def write_calibration(
    path: str | Path, cal: CameraCalibration, camera_name: str = "camera", provenance: str = ""
) -> None:
    """The calibration as ROS/OpenCV YAML at ``path``, atomically."""
    write_atomic(path, calibration_yaml(cal, camera_name, provenance))


def board_pose(view: BoardView, camera: CameraModel) -> tuple[Matrix, float]:
    """``camera_T_board`` from one view's points and a calibrated camera (IPPE for the
    plane, refined by Levenberg-Marquardt), and its RMS reprojection error (px)."""
    if len(view.tag_ids) < 1:
        raise CalibrationFailed(f"{view.name or 'view'}: no board tag found")
    obj = view.object_points.astype(np.float64).reshape(-1, 1, 3)
    pix = view.image_points.astype(np.float64).reshape(-1, 1, 2)
    ok, rvec, tvec = cv2.solvePnP(
        obj, pix, camera.matrix, camera.dist_coeffs, flags=cv2.SOLVEPNP_IPPE
    )
    if not ok:
        raise CalibrationFailed(f"{view.name or 'view'}: no board pose fits its corners")
    rvec, tvec = cv2.solvePnPRefineLM(obj, pix, camera.matrix, camera.dist_coeffs, rvec, tvec)
    proj, _ = cv2.projectPoints(obj, rvec, tvec, camera.matrix, camera.dist_coeffs)
    rms = float(np.sqrt(((proj - pix) ** 2).sum(axis=2).mean()))
    return transform(cv2.Rodrigues(rvec)[0], tvec.ravel()), rms


def mapping_error_px(a: CameraModel, b: CameraModel, inset: float = 0.1) -> float:
    """Largest pixel distance between where two camera models put the same rays, over the
    image less an ``inset`` border: how far apart two calibrations of one camera are
    where it matters (the corners beyond every view's points extrapolate: measured up to
    1.8 px at the very corner pixels)."""
    u, v = np.meshgrid(
        np.linspace(inset, 1.0 - inset, 17) * (a.width - 1),
        np.linspace(inset, 1.0 - inset, 13) * (a.height - 1),
    )
    px = np.column_stack((u.ravel(), v.ravel()))
    ideal = a.undistort_pixels(px)
    rays = np.column_stack(
        ((ideal[:, 0] - a.cx) / a.fx, (ideal[:, 1] - a.cy) / a.fy, np.ones(len(px)))
    )
    return float(np.linalg.norm(b.project(rays) - px, axis=1).max())
