"""``pbd calibrate board`` and ``pbd calibrate camera`` on boards the sim camera renders."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from pbd.cli import app
from pbd.perception import CameraModel, SimCamera, SimScene
from pbd.perception.board import AprilGrid
from pbd.perception.camera import load_camera

from .scenes import board_views

runner = CliRunner()
TRUE = CameraModel(640, 480, 545.0, 545.0, 318.0, 242.0, (-0.15, 0.03, 0.0, 0.0, 0.0))
BOARD = AprilGrid(5, 7, 0.022, 0.3)
BOARD_ARGS = ["--rows", "5", "--cols", "7", "--tag-size", "0.022"]


@pytest.fixture(scope="module")
def shots(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("shots")
    sim = SimCamera(TRUE, rng=np.random.default_rng(3))
    scene = SimScene(objects=[BOARD.sim_object(np.eye(4))])
    for i, pose in enumerate(board_views(BOARD, TRUE, 9, seed=4)):
        cv2.imwrite(str(folder / f"shot{i:02d}.png"), sim.render(scene, pose))
    return folder


def test_camera_calibration_from_a_folder_of_images(shots: Path, tmp_path: Path) -> None:
    out = tmp_path / "wrist.yaml"
    result = runner.invoke(
        app, ["calibrate", "camera", str(shots), "--out", str(out), "--json", *BOARD_ARGS]
    )
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["problems"] == [] and report["written"] == str(out)
    assert report["reprojection_error_px"] < 0.2 and len(report["views_used"]) == 9
    cam = load_camera(out)
    assert cam.fx == pytest.approx(TRUE.fx, rel=3e-3) and cam.cy == pytest.approx(TRUE.cy, abs=1.5)
    assert cam.distortion[0] == pytest.approx(TRUE.distortion[0], abs=0.03)
    text = runner.invoke(app, ["calibrate", "camera", str(shots), "--out", str(out), *BOARD_ARGS])
    assert text.exit_code == 0 and "reprojection error" in text.output and "wrote" in text.output


def test_poor_coverage_writes_nothing_unless_forced(shots: Path, tmp_path: Path) -> None:
    out = tmp_path / "wrist.yaml"
    strict = ["--min-coverage", "1.0", "--grid", "16"]  # 256 regions: never all covered
    refused = runner.invoke(
        app, ["calibrate", "camera", str(shots), "--out", str(out), *BOARD_ARGS, *strict]
    )
    assert refused.exit_code == 1 and "regions" in refused.output and not out.exists()
    forced = runner.invoke(
        app, ["calibrate", "camera", str(shots), "--out", str(out), *BOARD_ARGS, *strict, "--force"]
    )
    assert forced.exit_code == 0 and out.exists()


def test_too_few_views_and_the_wrong_board_fail_with_code_1(shots: Path, tmp_path: Path) -> None:
    out = tmp_path / "wrist.yaml"
    two = sorted(shots.iterdir())[:2]
    few = runner.invoke(
        app, ["calibrate", "camera", *map(str, two), "--out", str(out), *BOARD_ARGS]
    )
    assert few.exit_code == 1 and "at least 3" in few.output and not out.exists()
    other = runner.invoke(
        app,
        ["calibrate", "camera", str(shots), "--out", str(out), "--first-id", "100", *BOARD_ARGS],
    )
    assert other.exit_code == 1 and not out.exists()


def test_usage_errors_exit_2(shots: Path, tmp_path: Path) -> None:
    out = tmp_path / "wrist.yaml"
    odd = tmp_path / "odd.png"
    cv2.imwrite(str(odd), np.zeros((240, 320), np.uint8))
    not_image = tmp_path / "notes.png"
    not_image.write_text("hello")
    for args, words in (
        (["missing.png"], "no such file"),
        ([str(not_image)], "not an image"),
        ([str(next(shots.iterdir())), str(odd)], "one camera mode"),
        ([str(shots), "--model", "fisheye"], "--model"),
        ([str(shots), "--rows", "1"], "board"),
    ):
        result = runner.invoke(app, ["calibrate", "camera", *args, "--out", str(out)])
        assert result.exit_code == 2, (args, result.output)
        assert words in result.output
        assert "Traceback" not in result.output
    assert not out.exists()
    nowhere = runner.invoke(
        app, ["calibrate", "camera", str(shots), "--out", str(not_image / "cam.yaml")]
    )
    assert nowhere.exit_code == 2 and "is not a folder" in nowhere.output


def test_the_board_prints_as_pdf_and_png(tmp_path: Path) -> None:
    pdf, png = tmp_path / "board.pdf", tmp_path / "board.png"
    made = runner.invoke(app, ["calibrate", "board", str(pdf), *BOARD_ARGS])
    assert made.exit_code == 0 and "AprilGrid 5x7" in made.output
    assert pdf.read_bytes().startswith(b"%PDF")
    made = runner.invoke(app, ["calibrate", "board", str(png), "--dpi", "200", *BOARD_ARGS])
    assert made.exit_code == 0
    img = cv2.imread(str(png), cv2.IMREAD_GRAYSCALE)
    w, h = BOARD.page_m()
    assert img.shape == (round(h / 0.0254 * 200), round(w / 0.0254 * 200))
    bad = runner.invoke(app, ["calibrate", "board", str(tmp_path / "board.svg")])
    assert bad.exit_code == 2 and ".pdf or .png" in bad.output
