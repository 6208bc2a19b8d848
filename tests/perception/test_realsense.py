"""RealSense depth through librealsense itself: a recording that librealsense writes (its
software device fed a rendered colour image and depth, its recorder), replayed by
``realsense:///file.db3`` through librealsense's pipeline and its depth-to-colour
alignment; what comes out is the rendered frame, and its point cloud lies on the table
and on the boxes (the issue's bar: 2 mm). No camera is attached here: the live path is
checked for the error it gives."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from pbd.cell.errors import CellError
from pbd.cell.franka.camera import SourceCamera
from pbd.cell.interfaces import CameraMount
from pbd.dsl.cell_limits import camera_device_problem
from pbd.perception import CameraModel, SimCamera, SimObject, SimScene, SimTable
from pbd.perception.depth import point_cloud
from pbd.perception.sources import EndOfStream, ImageFolder, SourceError, open_source

from .scenes import look_down
from .test_depth import box_distance

rs = pytest.importorskip("pyrealsense2", reason="the realsense extra is not installed")

DEPTH_UNITS = 0.0001
"""Metres per raw unit of the recording (0.1 mm, the D400's finest setting)."""
FRAMES = 8


def record(path: Path, camera: CameraModel, image: np.ndarray, depth: np.ndarray, n: int) -> None:
    """``n`` frame pairs of ``image`` (grey, sent as RGB) and ``depth`` (metres) from a
    librealsense software device whose depth and colour share ``camera``, recorded by
    librealsense's recorder into ``path``."""
    device = rs.software_device()
    depth_sensor, color_sensor = device.add_sensor("Depth"), device.add_sensor("Color")
    intrinsics = rs.intrinsics()
    intrinsics.width, intrinsics.height = camera.width, camera.height
    intrinsics.fx, intrinsics.fy, intrinsics.ppx, intrinsics.ppy = (
        camera.fx, camera.fy, camera.cx, camera.cy,
    )  # fmt: skip
    intrinsics.model, intrinsics.coeffs = rs.distortion.none, [0.0] * 5
    profiles = []
    for sensor, kind, fmt, bpp, uid in (
        (depth_sensor, rs.stream.depth, rs.format.z16, 2, 0),
        (color_sensor, rs.stream.color, rs.format.rgb8, 3, 1),
    ):
        stream = rs.video_stream()
        stream.type, stream.index, stream.uid = kind, 0, uid
        stream.width, stream.height, stream.fps = camera.width, camera.height, 30
        stream.bpp, stream.fmt, stream.intrinsics = bpp, fmt, intrinsics
        profiles.append(sensor.add_video_stream(stream))
    depth_sensor.add_read_only_option(rs.option.depth_units, DEPTH_UNITS)
    same = rs.extrinsics()
    same.rotation, same.translation = [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0], [0.0, 0.0, 0.0]
    profiles[0].register_extrinsics_to(profiles[1], same)
    device.register_info(rs.camera_info.serial_number, "424242")
    raw = np.where(np.isnan(depth), 0, np.round(depth / DEPTH_UNITS)).astype(np.uint16)
    rgb = np.ascontiguousarray(np.repeat(image[:, :, None], 3, axis=2))
    recorder = rs.recorder(str(path), device)
    sensors = recorder.query_sensors()
    for sensor in sensors:
        sensor.open(sensor.get_stream_profiles()[0])
        sensor.start(lambda frame: None)
    for i in range(n):
        for sensor, profile, pixels, bpp in (
            (depth_sensor, profiles[0], raw, 2),
            (color_sensor, profiles[1], rgb, 3),
        ):
            frame = rs.software_video_frame()
            frame.pixels, frame.bpp, frame.stride = pixels, bpp, camera.width * bpp
            frame.timestamp, frame.frame_number = i * 1000.0 / 30, i
            frame.domain = rs.timestamp_domain.hardware_clock
            frame.profile = profile.as_video_stream_profile()
            sensor.on_video_frame(frame)
        time.sleep(0.01)  # the recorder writes on its own thread
    time.sleep(0.1)
    for sensor in sensors:
        sensor.stop()
        sensor.close()
    del recorder  # closes the file


def test_a_recording_replays_its_frames_with_depth_aligned(tmp_path: Path) -> None:
    camera = CameraModel(320, 240, 300.0, 300.0, 159.5, 119.5)
    turned = np.eye(4)
    turned[:3, 3] = (0.1, 0.04, 0.0)
    boxes = [SimObject((0.1, 0.06, 0.03), np.eye(4)), SimObject((0.05, 0.05, 0.09), turned)]
    scene = SimScene(table=SimTable(size_xy=(0.5, 0.4)), objects=boxes)
    pose = look_down(0.02, 0.0, 0.45, tilt=0.2)
    sim = SimCamera(camera)
    image, depth = sim.render(scene, pose), sim.render_depth(scene, pose)
    path = tmp_path / "bench.db3"
    record(path, camera, image, depth, FRAMES)
    source = open_source(f"realsense://{path}", tmp_path)
    try:
        assert source.depth_scale == pytest.approx(DEPTH_UNITS)
        assert source.intrinsics.fx == pytest.approx(camera.fx)
        grey, metres, _ = source.read_depth()
        assert np.array_equal(grey, image)
        # librealsense's alignment splats each depth pixel onto the colour pixels it covers:
        # nothing where nothing was, a few holes where a tilted surface stretches, and the
        # depth within a few of the recording's units
        assert not np.any(~np.isnan(metres) & np.isnan(depth))
        assert np.mean(np.isnan(metres) & ~np.isnan(depth)) < 0.05
        assert np.nanmax(np.abs(metres - depth)) < 5 * DEPTH_UNITS
        frame = SourceCamera(
            source, camera, CameraMount("flange", np.eye(4)), lambda _: pose, lambda: 0.0,
            depth=True,
        ).capture()  # fmt: skip
        assert frame.depth is not None and frame.depth.shape == image.shape
        cloud = point_cloud(frame.depth, camera, frame.world_T_camera, stride=2)
        nearest = np.minimum(
            np.abs(cloud.points[:, 2]), np.min([box_distance(cloud.points, b) for b in boxes], 0)
        )
        assert len(cloud) > 1000 and nearest.max() < 0.002
        with pytest.raises(EndOfStream):  # a loaded machine may lose a recording's first
            for _ in range(FRAMES):  # frames: every one is the same, and the end comes
                source.read_depth()
    finally:
        source.close()


def test_a_camera_not_connected_is_named(tmp_path: Path) -> None:
    with pytest.raises(SourceError, match=r"no RealSense with serial 000000000000 \(connected"):
        open_source("realsense://000000000000", tmp_path)
    with pytest.raises(SourceError, match="no RealSense connected"):
        open_source("realsense://", tmp_path)
    with pytest.raises(SourceError, match="no such recording"):
        open_source(f"realsense://{tmp_path / 'missing.db3'}", tmp_path)


def test_depth_asked_of_a_camera_without_it_is_a_cell_error(tmp_path: Path) -> None:
    camera = CameraModel(64, 48, 60.0, 60.0, 31.5, 23.5)
    (tmp_path / "a.png").write_bytes(b"")  # unreadable, never read: the check comes first
    folder = ImageFolder(tmp_path / "a.png")
    cam = SourceCamera(
        folder, camera, CameraMount("flange", np.eye(4)), lambda _: np.eye(4), lambda: 0.0,
        depth=True,
    )  # fmt: skip
    with pytest.raises(CellError, match="delivers no depth"):
        cam.capture()


@pytest.mark.parametrize(
    ("device", "ok"),
    [
        ("realsense://", True),
        ("realsense://213622070123", True),
        ("realsense:///data/run.db3", True),
        ("realsense://bad serial", False),
    ],
)
def test_the_cell_file_takes_realsense_addresses(device: str, ok: bool) -> None:
    problem = camera_device_problem(device)
    assert (problem is None) == ok, problem
