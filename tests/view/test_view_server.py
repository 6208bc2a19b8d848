"""The server serves the viser client, and its scene graph follows a sim run."""

from __future__ import annotations

import logging
import sys
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from pbd.bt.engine import Engine
from pbd.view.poses import from_viser
from pbd.view.server import QuietHandshakes, ViewerServer, is_loopback

from .conftest import CELL, TASK, make_viewer


def test_serves_the_viser_client_page(viewer: ViewerServer) -> None:
    assert viewer.url.startswith("http://127.0.0.1:")
    with urllib.request.urlopen(viewer.url, timeout=10) as response:
        assert response.status == 200
        html = response.read().decode("utf-8", "replace")
    assert html.lstrip().lower().startswith("<!doctype html>")
    assert "viser" in html.lower()
    assert len(html) > 100_000  # the bundled client, not an error page


def test_static_scene_holds_robot_table_objects_and_frames(viewer: ViewerServer) -> None:
    names = set(viewer.node_names())
    for expected in (
        "/table", "/tcp", "/camera", "/camera/frustum", "/controller",
        "/robot/panda_link0", "/robot/panda_hand",
        "/objects/wafer_tray#1/box", "/objects/wafer_tray#1/tag0", "/objects/wafer_tray#1/label",
        "/frames/wafer_tray#1/pre_grasp", "/frames/wafer_tray#1/grasp",
        "/frames/wafer_tray#1/post_grasp", "/frames/stack_plate#20/wafer_tray/place",
    ):  # fmt: skip
        assert expected in names, expected
    shapes = [n for n in names if n.startswith("/robot/") and "/shape" in n]
    assert len(shapes) == 11  # every <visual> of the shipped Panda URDF
    assert not any(n.startswith("/memory/") for n in names)  # no engine, no memory


def _node_pose(viewer: ViewerServer, name: str) -> np.ndarray:
    handle = viewer.server.scene.get_handle_by_name(name)
    assert handle is not None, name
    return from_viser(handle.wxyz, handle.position)


def test_scene_follows_a_short_sim_run(examples: Path) -> None:
    engine = Engine.load(examples / TASK, examples / CELL)
    viewer = make_viewer(examples, engine)
    try:
        viewer.attach_engine(engine)
        start_hand = _node_pose(viewer, "/robot/panda_hand")
        for _ in range(400):  # home, survey, perceive: the memory fills
            engine.tick()
            if len(engine.memory.instances()) == 5:
                break
        for _ in range(25):
            engine.tick()
        viewer.update()
        names = set(viewer.node_names())
        for instance in ("wafer_tray#1", "wafer_tray#2", "wafer_tray#3", "stack_plate#20"):
            assert f"/memory/{instance}" in names
        assert "/frames/wafer_tray#2/pre_grasp" in names
        assert "/frames/stack_plate#20/wafer_tray/pre_place" in names
        # the robot moved and the drawn links sit where the kinematics put them
        hand = _node_pose(viewer, "/robot/panda_hand")
        assert np.linalg.norm(hand[:3, 3] - start_hand[:3, 3]) > 0.05
        arm = engine.cell.arm
        expected = arm.world_T_base @ arm.model.link_poses(arm.q)["panda_hand"]
        np.testing.assert_allclose(hand, expected, atol=1e-6)
        np.testing.assert_allclose(_node_pose(viewer, "/tcp"), arm.tcp_pose(), atol=1e-6)
        # the fingers stand apart by the gripper's opening
        left = _node_pose(viewer, "/robot/panda_leftfinger")[:3, 3]
        right = _node_pose(viewer, "/robot/panda_rightfinger")[:3, 3]
        assert np.linalg.norm(left - right) == pytest.approx(engine.cell.gripper.width, abs=1e-9)
        # grasp frames are drawn at the believed pose of the instance
        est = engine.memory.get("wafer_tray#2")
        grasp = engine.task.objects["wafer_tray"].type.grasp.grasp.matrix()
        drawn = _node_pose(viewer, "/frames/wafer_tray#2/grasp")
        np.testing.assert_allclose(drawn, est.pose @ grasp, atol=1e-6)
        # the tree panel reflects the run
        assert viewer.status.successes >= 3
        assert "wafer_tray_stacking" in viewer._status_md.content
        assert "**Succeeded** " in viewer._status_md.content
    finally:
        viewer.stop()


@pytest.mark.parametrize(
    ("host", "loopback"),
    [("127.0.0.1", True), ("localhost", True), ("::1", True), ("127.0.0.2", True),
     ("0.0.0.0", False), ("192.0.2.7", False), ("myhost.example", False)],
)  # fmt: skip
def test_is_loopback(host: str, loopback: bool) -> None:
    assert is_loopback(host) is loopback


def test_stop_is_idempotent_and_closes_the_port(viewer: ViewerServer) -> None:
    url = viewer.url
    viewer.stop()
    viewer.stop()
    with pytest.raises(OSError):
        urllib.request.urlopen(url, timeout=2)


def test_update_if_due_limits_refreshes_to_the_wall_rate(examples: Path) -> None:
    now = [0.0]
    engine = Engine.load(examples / TASK, examples / CELL)
    viewer = ViewerServer(engine.cell, port=0, clock=lambda: now[0], refresh_hz=30.0)
    viewer.start()
    try:
        assert viewer.editor.editor.frames() == []  # no object types known yet
        viewer.attach_engine(engine)  # after start(): the task's types become editable
        assert "wafer_tray · grasp · pre_grasp" in viewer.editor.dropdown.options
        due = []
        for _ in range(100):  # 100 ticks in 1 s of wall time
            engine.tick()
            due.append(viewer.update_if_due())
            now[0] += 0.01
        assert 30 <= sum(due) <= 34
        assert due[0] is True and due[1] is False
    finally:
        viewer.stop()


def test_a_browsers_dropped_connection_is_no_error(viewer: ViewerServer) -> None:
    """websockets logs a connection closed before its request (browsers open such
    speculative connections) as an error with a traceback; the viewer makes it debug.
    (viser drops the record too, but only after serving its first HTTP request.)"""
    logger = logging.getLogger("websockets.server")
    quiet = [f for f in logger.filters if isinstance(f, QuietHandshakes)]
    assert len(quiet) == 1  # installed by start(), once however many viewers start

    def passed(message: str) -> logging.LogRecord:
        try:
            raise EOFError("stream ends after 0 bytes, before end of line")
        except EOFError:
            record = logger.makeRecord(logger.name, logging.ERROR, __file__, 1, message, (),
                                       sys.exc_info())  # fmt: skip
        assert quiet[0].filter(record)
        return record

    dropped = passed("opening handshake failed")
    assert (dropped.levelno, dropped.exc_info) == (logging.DEBUG, None)
    other = passed("connection handler failed")
    assert other.levelno == logging.ERROR and other.exc_info is not None


def test_a_camera_with_depth_shows_its_point_cloud(examples: Path) -> None:
    """``camera.depth``: after the first look the scene has ``/depth/points``, the world
    points of the frame, most of them on the table (z = 0)."""
    import json

    cell = examples / CELL
    doc = json.loads(cell.read_text())
    doc["camera"]["depth"] = True
    cell.write_text(json.dumps(doc))
    engine = Engine.load(examples / TASK, cell)
    viewer = make_viewer(examples, engine)
    try:
        viewer.attach_engine(engine)
        for _ in range(400):
            engine.tick()
            if engine.eyes.last_frame is not None:
                break
        assert "/depth/points" in viewer.node_names()
        points = viewer.server.scene.get_handle_by_name("/depth/points").points
        assert len(points) == (480 // 4) * (640 // 4)
        assert np.median(np.abs(points[:, 2])) < 0.001
    finally:
        viewer.stop()
        engine.close()
