"""Calibration with a chessboard and a ChArUco board: rendered through a camera with known
intrinsics and distortion, found with OpenCV's detectors, solved by pbd's calibrate —
the intrinsics come back within 0.5 %; and the boards' own rules (a chessboard counts
only whole, a ChArUco board in part)."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from pbd.cli import app
from pbd.perception import CameraModel
from pbd.perception.boards import CharucoBoard, Chessboard, print_png, render_board
from pbd.perception.calibration import calibrate, collect_views, find_board
from pbd.perception.camera import load_camera

from .scenes import print_views

TRUE = CameraModel(640, 480, 530.0, 528.0, 322.5, 236.0, (-0.21, 0.05, 0.001, -0.0005, 0.0))
BOARDS = {"chessboard": Chessboard(), "charuco": CharucoBoard()}
runner = CliRunner()


def extent(board) -> tuple[float, float]:
    return board.squares_x * board.square_m, board.squares_y * board.square_m


@pytest.fixture(scope="module")
def shots(tmp_path_factory) -> dict[str, Path]:
    """Twelve rendered views of each board, as image folders."""
    out = {}
    for name, board in BOARDS.items():
        folder = tmp_path_factory.mktemp(name)
        rng = np.random.default_rng(0)
        for i, pose in enumerate(print_views(extent(board), 12)):
            cv2.imwrite(str(folder / f"{i:02d}.png"), render_board(board, TRUE, pose, rng=rng))
        out[name] = folder
    return out


def read(folder: Path) -> list[np.ndarray]:
    return [cv2.imread(str(f), cv2.IMREAD_GRAYSCALE) for f in sorted(folder.iterdir())]


@pytest.mark.parametrize("name", sorted(BOARDS))
def test_intrinsics_are_recovered_within_half_a_percent(shots, name: str) -> None:
    board = BOARDS[name]
    views = [find_board(img, board, str(i)) for i, img in enumerate(read(shots[name]))]
    cal = calibrate(views, (640, 480), board)
    c = cal.camera
    for got, true in ((c.fx, TRUE.fx), (c.fy, TRUE.fy), (c.cx, TRUE.cx), (c.cy, TRUE.cy)):
        assert got == pytest.approx(true, rel=5e-3)
    assert c.distortion[0] == pytest.approx(TRUE.distortion[0], abs=0.02)
    assert cal.rms_px < 0.3 and cal.problems() == []


def test_the_solve_is_opencvs_on_the_same_detections(shots) -> None:
    """pbd's calibrate adds checks, not a different solver: the same corners through
    cv2.calibrateCamera give the same intrinsics."""
    board = BOARDS["charuco"]
    views = [find_board(img, board) for img in read(shots["charuco"])]
    cal = calibrate(views, (640, 480), board)
    used = [v for v in views if len(v.object_points) >= board.min_points]
    rms, k, _, _, _ = cv2.calibrateCamera(
        [v.object_points.astype(np.float32) for v in used],
        [v.image_points.astype(np.float32) for v in used],
        (640, 480),
        None,
        None,
    )
    assert cal.rms_px == pytest.approx(rms, rel=1e-3)
    assert cal.camera.fx == pytest.approx(k[0, 0], rel=1e-4)


def test_a_chessboard_counts_only_whole_and_a_charuco_board_in_part() -> None:
    chess, charuco = BOARDS["chessboard"], BOARDS["charuco"]
    # Aimed at the board's right edge from close: part of it is out of the image.
    close = print_views(extent(chess), 1, seed=3)[0]
    close[:3, 3] += close[:3, :3] @ np.array([0.08, 0.0, 0.0])
    cut = render_board(chess, TRUE, close)
    assert len(find_board(cut, chess).object_points) == 0
    close = print_views(extent(charuco), 1, seed=3)[0]
    close[:3, 3] += close[:3, :3] @ np.array([0.08, 0.0, 0.0])
    part = find_board(render_board(charuco, TRUE, close), charuco)
    assert charuco.min_points <= len(part.object_points) < 24
    # Every corner found lies where the board's geometry puts it.
    rvec, _ = cv2.Rodrigues(close[:3, :3])
    expected, _ = cv2.projectPoints(part.object_points, rvec, close[:3, 3], TRUE.matrix,
                                    TRUE.dist_coeffs)  # fmt: skip
    assert np.abs(expected.reshape(-1, 2) - part.image_points).max() < 0.5


def test_a_still_camera_gives_one_view_not_one_per_frame(shots) -> None:
    frames = read(shots["charuco"])
    progress = []
    views, size = collect_views(
        [frames[0]] * 5 + frames[1:4], BOARDS["charuco"], max_views=10, on_view=progress.append
    )
    assert size == (640, 480) and len(views) == 4
    assert [p.frames for p in progress] == [1, 6, 7, 8]
    assert progress[0].rms_px is None and progress[-1].rms_px is not None


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        ({"squares_x": 2}, "at least 3 x 3"),
        ({"square_m": 0.0}, "square size"),
        ({"marker_m": 0.04}, "below the square size"),
        ({"dictionary": "DICT_9X9"}, "unknown dictionary"),
        ({"squares_x": 12, "squares_y": 10, "dictionary": "DICT_4X4_50"}, "has 50 markers"),
    ],
)
def test_a_board_that_cannot_exist_is_refused(bad: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        CharucoBoard(**bad)


def test_the_printed_board_states_its_true_scale() -> None:
    data = print_png(Chessboard(square_m=0.02), dpi=254.0)  # 10 px per mm
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE)
    assert img.shape == (8 * 200, 11 * 200)  # 6 + 2 squares of margin by 9 + 2, 200 px each
    pos = data.index(b"pHYs")
    assert int.from_bytes(data[pos + 4 : pos + 8], "big") == 10000  # pixels per metre


def test_cli_calibrates_from_a_folder_and_live_from_a_camera_url(shots, tmp_path: Path) -> None:
    out = tmp_path / "cam.yaml"
    args = ["calibrate", "camera", str(shots["charuco"]), "--board", "charuco", "--out", str(out)]
    done = runner.invoke(app, [*args, "--json"])
    assert done.exit_code == 0, done.output
    assert json.loads(done.stdout)["board"].startswith("ChArUco 7x5")
    cam = load_camera(out)
    assert cam.fx == pytest.approx(TRUE.fx, rel=5e-3) and cam.cy == pytest.approx(TRUE.cy, rel=5e-3)
    live = tmp_path / "live.yaml"
    done = runner.invoke(
        app,
        ["calibrate", "camera", "--camera", str(shots["chessboard"]), "--board", "chessboard",
         "--views", "6", "--out", str(live)],
    )  # fmt: skip
    assert done.exit_code == 0, done.output
    assert "view 6/6" in done.output and "px RMS" in done.output
    assert "6 view(s) taken from" in live.read_text()
    assert load_camera(live).fx == pytest.approx(TRUE.fx, rel=5e-3)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--board", "chessboard", "--marker-size", "0.01"], "ChArUco option"),
        (["--board", "dots"], "--board must be one of"),
        (["--board", "charuco", "--square-size", "0.02", "--marker-size", "0.03"], "below"),
    ],
)
def test_cli_refuses_a_board_that_does_not_fit_its_kind(
    shots, tmp_path: Path, args: list[str], message: str
) -> None:
    out = tmp_path / "cam.yaml"
    done = runner.invoke(
        app, ["calibrate", "camera", str(shots["charuco"]), "--out", str(out), *args]
    )
    assert done.exit_code == 2 and message in done.output and not out.exists()


def test_cli_names_the_board_it_looked_for_when_none_is_found(shots, tmp_path: Path) -> None:
    out = tmp_path / "cam.yaml"
    done = runner.invoke(
        app,
        ["calibrate", "camera", str(shots["charuco"]), "--board", "chessboard",
         "--squares-x", "8", "--out", str(out)],
    )  # fmt: skip
    assert done.exit_code == 1 and "chessboard 8x6" in done.output and not out.exists()


def test_cli_writes_the_intrinsics_into_the_cell_file(shots, tmp_path: Path) -> None:
    """``--cell``: the cell file's camera gets the calibration, every other byte kept."""
    from examples_copy import REPO

    from pbd.bt.engine import load_cell

    cell = tmp_path / "cell.json"
    original = (REPO / "examples" / "cells" / "sim_panda.json").read_text()
    cell.write_text(original.replace('"../objects/trays.json"', '"objects/trays.json"'))
    (tmp_path / "objects").mkdir()
    (tmp_path / "objects" / "trays.json").write_text(
        (REPO / "examples" / "objects" / "trays.json").read_text()
    )
    before = cell.read_text()
    done = runner.invoke(
        app,
        ["calibrate", "camera", str(shots["charuco"]), "--board", "charuco",
         "--out", str(tmp_path / "cam.yaml"), "--cell", str(cell)],
    )  # fmt: skip
    assert done.exit_code == 0, done.output
    camera = load_cell(cell)[0].camera
    assert camera.fx == pytest.approx(TRUE.fx, rel=5e-3)
    assert camera.distortion[0] == pytest.approx(TRUE.distortion[0], abs=0.02)
    after = cell.read_text()
    assert after.split('"camera"')[0] == before.split('"camera"')[0]  # the rest as it was
    assert after.split('"gripper"')[1] == before.split('"gripper"')[1]
