"""Camera calibration from rendered AprilGrid views at known intrinsics, and the board."""

from __future__ import annotations

import struct
import zlib

import cv2
import numpy as np
import pytest

from pbd.files import write_atomic
from pbd.perception import CameraModel, SimCamera, SimScene
from pbd.perception.board import AprilGrid
from pbd.perception.calibration import (
    BoardView,
    CalibrationFailed,
    calibrate,
    calibration_yaml,
    find_board,
    mapping_error_px,
    write_calibration,
)
from pbd.perception.camera import load_camera

from .scenes import board_views

TRUE = CameraModel(640, 480, 530.0, 528.0, 322.5, 236.0, (-0.21, 0.05, 0.001, -0.0005, 0.0))
BOARD = AprilGrid()


@pytest.fixture(scope="module")
def views():
    sim = SimCamera(TRUE, rng=np.random.default_rng(0))
    scene = SimScene(objects=[BOARD.sim_object(np.eye(4))])
    return [
        find_board(sim.render(scene, pose), BOARD, f"view{i}")
        for i, pose in enumerate(board_views(BOARD, TRUE, 10))
    ]


def test_intrinsics_and_distortion_are_recovered_from_rendered_views(views):
    cal = calibrate(views, (640, 480), BOARD)
    c = cal.camera
    assert c.fx == pytest.approx(TRUE.fx, rel=2e-3) and c.fy == pytest.approx(TRUE.fy, rel=2e-3)
    assert c.cx == pytest.approx(TRUE.cx, abs=1.0) and c.cy == pytest.approx(TRUE.cy, abs=1.0)
    assert mapping_error_px(TRUE, c) < 0.5  # the distortion, as the image sees it
    assert cal.rms_px < 0.2
    assert cal.problems() == []
    assert set(cal.per_view_rms_px) == {v.name for v in views}


def test_the_yaml_is_what_load_camera_reads(views, tmp_path):
    cal = calibrate(views, (640, 480), BOARD)
    path = tmp_path / "camera.yaml"
    write_calibration(path, cal, "wrist", "from tests")
    loaded = load_camera(path)
    assert (loaded.width, loaded.height) == (640, 480)
    assert loaded.fx == pytest.approx(cal.camera.fx, rel=1e-9)
    assert loaded.distortion == pytest.approx(cal.camera.distortion, rel=1e-8)
    text = path.read_text()
    assert "distortion_model: plumb_bob" in text and "reprojection error" in text
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left behind


def test_a_failed_write_leaves_the_old_file(tmp_path):
    path = tmp_path / "camera.yaml"
    path.write_text("old")

    def disk_full(tmp):
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        write_atomic(path, "new", check=disk_full)
    assert path.read_text() == "old" and list(tmp_path.iterdir()) == [path]


def _left_half(view: BoardView) -> BoardView:
    """The view with only the tags whose corners all lie in the image's left half."""
    keep = [
        k for k in range(len(view.tag_ids)) if (view.image_points[4 * k : 4 * k + 4, 0] < 300).all()
    ]
    rows = [4 * k + j for k in keep for j in range(4)]
    return BoardView(
        view.name,
        view.object_points[rows],
        view.image_points[rows],
        tuple(view.tag_ids[k] for k in keep),
    )


def test_coverage_names_the_empty_image_regions(views):
    assert calibrate(views, (640, 480), BOARD, grid=8).coverage.grid == 8
    left = [v for v in map(_left_half, views) if len(v.tag_ids) >= 4]
    cal = calibrate(left, (640, 480), BOARD)
    [problem] = [p for p in cal.problems() if "regions" in p]
    named = problem.split("in:")[1]
    assert "right" in named and " left" not in named


def test_too_few_views_fail_clearly(views):
    two_tags = [
        BoardView(v.name, v.object_points[:8], v.image_points[:8], v.tag_ids[:2]) for v in views
    ]
    with pytest.raises(CalibrationFailed, match="at least 3"):
        calibrate(two_tags, (640, 480), BOARD)


def test_a_square_on_board_is_reported(views):
    cal = calibrate(views, (640, 480), BOARD)
    assert not [p for p in cal.problems() if "tilted" in p]
    assert [p for p in cal.problems(min_tilt_deg=80.0) if "tilted" in p]


def test_the_board_layout_and_its_prints_are_at_true_scale():
    board = AprilGrid(3, 4, 0.03, 0.3, first_id=10)
    assert list(board.ids) == list(range(10, 22))
    # Kalibr's frame: tag first_id at the bottom left, ids along x first.
    assert board.object_points(10)[3, :2] == pytest.approx([0.0, 0.0])
    assert board.object_points(11)[3, 0] == pytest.approx(0.039)
    assert board.object_points(14)[3, 1] == pytest.approx(0.039)
    png = board.to_png(dpi=254.0)  # 10 px per mm
    ihdr = png.find(b"pHYs")
    assert struct.unpack(">IIB", png[ihdr + 4 : ihdr + 13]) == (10000, 10000, 1)
    assert (
        zlib.crc32(png[ihdr : ihdr + 13]) & 0xFFFFFFFF
        == struct.unpack(">I", png[ihdr + 13 : ihdr + 17])[0]
    )
    img = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_GRAYSCALE)
    w, h = board.page_m()
    assert img.shape == (round(h * 1e4), round(w * 1e4))
    found = find_board(img, board)
    assert sorted(found.tag_ids) == list(board.ids)
    # Tag 10's black square is 30 mm = 300 px wide in the print.
    k = found.tag_ids.index(10)
    corners = found.image_points[4 * k : 4 * k + 4]
    assert np.linalg.norm(corners[1] - corners[0]) == pytest.approx(300.0, abs=1.0)
    pdf = board.to_pdf()
    assert pdf.startswith(b"%PDF-1.4") and pdf.rstrip().endswith(b"%%EOF")
    xref = int(pdf.rsplit(b"startxref", 1)[1].split()[0])
    offsets = [int(line.split()[0]) for line in pdf[xref:].split(b"\n")[3:8]]
    for k, off in enumerate(offsets, start=1):
        assert pdf[off:].startswith(f"{k} 0 obj".encode())
    width_pt, height_pt = (
        float(x) for x in pdf.split(b"/MediaBox [0 0 ")[1].split(b"]")[0].split()
    )
    assert width_pt == pytest.approx(w / 0.0254 * 72.0, abs=1e-2)
    assert height_pt == pytest.approx(h / 0.0254 * 72.0, abs=1e-2)


def test_bad_boards_are_refused():
    for kwargs, word in (
        ({"rows": 1}, "2 x 2"),
        ({"spacing": 0.1}, "spacing"),
        ({"family": "tag99"}, "family"),
        ({"first_id": 580}, "not all"),
    ):
        with pytest.raises(ValueError, match=word):
            AprilGrid(**kwargs)


def test_yaml_text_parses_with_opencv(views):
    text = calibration_yaml(calibrate(views, (640, 480), BOARD))
    fs = cv2.FileStorage("%YAML:1.0\n---\n" + text, cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_MEMORY)
    assert fs.getNode("image_width").real() == 640
    fs.release()
