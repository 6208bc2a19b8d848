"""Camera calibration with each board pbd takes, against OpenCV's usual path, in one run.

Views of an AprilGrid (the sim camera), a chessboard and a ChArUco board (rendered
through the same camera's distortion, :func:`pbd.perception.boards.render_board`) from
0.22-0.4 m, tilted up to 40°, with sensor noise, at known intrinsics. For each board:

* **pbd**: ``find_board`` + ``calibrate`` (what ``pbd calibrate camera`` runs);
* **OpenCV**: the path its tutorials teach, solved by the same ``cv2.calibrateCamera`` —
  ``findChessboardCorners`` + ``cornerSubPix`` (11x11) for the chessboard, the
  ``CharucoDetector`` alone for ChArUco, aruco with sub-pixel corner refinement for the
  AprilGrid's tags.

Reported: the error of fx, fy, cx, cy against the truth (% of the true value), the RMS
reprojection error, the largest distance between where the solved and the true model put
the same ray over the image less a 10 % border (``mapping_error_px``), views used.

    python benchmarks/calibration.py --json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pbd.perception import CameraModel, SimCamera, SimScene
from pbd.perception.board import AprilGrid
from pbd.perception.boards import BoardView, CharucoBoard, Chessboard, render_board
from pbd.perception.calibration import calibrate, find_board, mapping_error_px
from tests.perception.scenes import board_views, print_views

TRUE = CameraModel(640, 480, 530.0, 528.0, 322.5, 236.0, (-0.21, 0.05, 0.001, -0.0005, 0.0))


def images(board, views: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    if isinstance(board, AprilGrid):
        sim = SimCamera(TRUE, rng=rng)
        scene = SimScene(objects=[board.sim_object(np.eye(4))])
        return [sim.render(scene, pose) for pose in board_views(board, TRUE, views, seed)]
    extent = (board.squares_x * board.square_m, board.squares_y * board.square_m)
    return [render_board(board, TRUE, p, rng=rng) for p in print_views(extent, views, seed)]


def opencv_view(gray: np.ndarray, board, name: str) -> BoardView:
    """The board's points as OpenCV's usual path finds them."""
    if isinstance(board, Chessboard):
        ok, corners = cv2.findChessboardCorners(gray, board.pattern)
        if not ok:
            return BoardView.empty(name)
        criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)
        corners = cv2.cornerSubPix(gray, corners, (11, 11), (-1, -1), criteria)
        return BoardView(name, board.corner_points, corners.reshape(-1, 2), ())
    if isinstance(board, CharucoBoard):
        corners, ids, _, _ = cv2.aruco.CharucoDetector(board._board).detectBoard(gray)
        if ids is None:
            return BoardView.empty(name)
        ids = ids.ravel()
        obj = np.asarray(board._board.getChessboardCorners(), float)[ids]
        return BoardView(name, obj, corners.reshape(-1, 2), tuple(int(i) for i in ids))
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    corners, ids, _ = cv2.aruco.ArucoDetector(dictionary, params).detectMarkers(gray)
    obj, pix, found = [], [], []
    for c, i in zip(corners, () if ids is None else ids.ravel(), strict=True):
        if int(i) in board.ids:
            obj.append(board.object_points(int(i)))
            pix.append(np.asarray(c, float).reshape(4, 2))
            found.append(int(i))
    if not obj:
        return BoardView.empty(name)
    return BoardView(name, np.vstack(obj), np.vstack(pix), tuple(found))


def solve(board, views: list[BoardView], ms: float) -> dict:
    cal = calibrate(views, (TRUE.width, TRUE.height), board)
    c = cal.camera
    return {
        "views_used": len(cal.views_used),
        **{
            f"{k}_error_pct": round(
                100.0 * (getattr(c, k) - getattr(TRUE, k)) / getattr(TRUE, k), 4
            )
            for k in ("fx", "fy", "cx", "cy")
        },
        "rms_px": round(cal.rms_px, 4),
        "mapping_error_px": round(mapping_error_px(TRUE, c), 3),
        "detect_ms_per_image": round(ms, 2),
    }


def run(views: int, seed: int) -> dict:
    boards = {
        "aprilgrid": AprilGrid(),
        "chessboard": Chessboard(),
        "charuco": CharucoBoard(),
    }
    out = {}
    for name, board in boards.items():
        shots = images(board, views, seed)
        entry = {"board": board.describe()}
        for method, find in (("pbd", find_board), ("opencv", opencv_view)):
            start = time.perf_counter()
            found = [find(img, board, f"view{i}") for i, img in enumerate(shots)]
            ms = (time.perf_counter() - start) * 1e3 / len(shots)
            entry[method] = solve(board, found, ms)
        out[name] = entry
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--views", type=int, default=12)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    results = {
        "benchmark": "calibration",
        "opencv": cv2.__version__,
        "camera": {
            "size": [TRUE.width, TRUE.height],
            "fx": TRUE.fx,
            "fy": TRUE.fy,
            "cx": TRUE.cx,
            "cy": TRUE.cy,
            "distortion": list(TRUE.distortion),
        },
        "views": args.views,
        "boards": run(args.views, args.seed),
    }
    if args.json:
        print(json.dumps(results))
        return
    for entry in results["boards"].values():
        print(entry["board"])
        for method in ("pbd", "opencv"):
            print(f"  {method:7s} {entry[method]}")


if __name__ == "__main__":
    main()
