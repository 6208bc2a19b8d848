"""Image sources: replay from a folder and a video, the simulated camera, device errors."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from pbd.perception import (
    EndOfStream,
    ImageFolder,
    OpenCVCamera,
    Perceiver,
    SimCameraSource,
    SourceError,
    TagTable,
    VideoFile,
)

from .scenes import look_down, mount


@pytest.fixture
def frames(sim, two_boxes):
    return [sim.render(two_boxes, look_down(dx, 0.0, 0.45)) for dx in (0.0, 0.01, 0.02)]


def test_image_folder_replays_in_name_order_and_ends(tmp_path, frames, camera):
    for i, img in enumerate(frames):
        cv2.imwrite(str(tmp_path / f"frame_{i:03d}.png"), img)
    (tmp_path / "notes.txt").write_text("not an image")
    source = ImageFolder(tmp_path, fps=10.0, start=5.0)
    perceiver = Perceiver(camera, TagTable([mount(1, "tray#1"), mount(2, "tray#2")]))
    for i, expected in enumerate(frames):
        img, stamp = source.read()
        assert np.array_equal(img, expected) and stamp == pytest.approx(5.0 + i / 10.0)
        assert len(perceiver.perceive(img, look_down(0.01 * i, 0.0, 0.45)).observations) == 2
    with pytest.raises(EndOfStream):
        source.read()
    single = ImageFolder(tmp_path / "frame_001.png")
    assert np.array_equal(single.read()[0], frames[1])


def test_image_folder_errors(tmp_path):
    with pytest.raises(SourceError, match="no such"):
        ImageFolder(tmp_path / "missing")
    with pytest.raises(SourceError, match="no images"):
        ImageFolder(tmp_path)
    (tmp_path / "broken.png").write_bytes(b"not a png")
    with pytest.raises(SourceError, match="not a readable image"):
        ImageFolder(tmp_path).read()


def test_video_file_replays_with_presentation_times(tmp_path, frames):
    path = tmp_path / "run.avi"
    writer = cv2.VideoWriter(
        str(path), cv2.VideoWriter_fourcc(*"FFV1"), 10.0, (640, 480), isColor=False
    )
    for img in frames:
        writer.write(img)
    writer.release()
    source = VideoFile(path)
    stamps = []
    for expected in frames:
        img, stamp = source.read()
        stamps.append(stamp)
        assert img.shape == (480, 640) and np.abs(img.astype(int) - expected).max() <= 2
    assert stamps == pytest.approx([0.0, 0.1, 0.2])
    with pytest.raises(EndOfStream):
        source.read()
    source.close()
    with pytest.raises(SourceError):
        VideoFile(tmp_path / "none.avi")


def test_sim_camera_source_renders_live_state_on_the_injected_clock(sim, two_boxes):
    poses = iter([look_down(0.0, 0.0, 0.45), look_down(0.6, 0.6, 0.45)])
    times = iter([1.5, 1.6])
    source = SimCameraSource(sim, lambda: two_boxes, lambda: next(poses), lambda: next(times))
    first, t1 = source.read()
    second, t2 = source.read()
    assert (t1, t2) == (1.5, 1.6)
    assert first.std() > second.std()  # tags in view, then bare table


def test_missing_camera_device_is_a_clear_error():
    with pytest.raises(SourceError, match="cannot open camera device 97"):
        OpenCVCamera(97)
