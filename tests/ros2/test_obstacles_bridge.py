"""The cell's static obstacles on ROS 2: a static TF frame each, and latched markers
that rclpy (the visualization_msgs wheel) decodes, read by late joiners; and
``pbd run --ros2`` / ``pbd teach --ros2`` publish the cell file's obstacles."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from interruptible import PBD, interrupt, reaped

pytest.importorskip("cyclonedds", reason="the ros2 extra is not installed: pip install 'pbd[ros2]'")

from pbd import geometry
from pbd.bt.engine import load_cell
from pbd.cell.cell_file import static_bodies
from pbd.cell.interfaces import Cell
from pbd.cell.registry import open_cell
from pbd.motion.scene import Body
from pbd.ros2 import loopback
from pbd.ros2.cell_bridge import OBSTACLE_NS, CellBridge
from pbd.ros2.msgs import Marker, MarkerArray, TFMessage, matrix_of_transform
from pbd.ros2.node import Node
from pbd.ros2.qos import latched, tf, tf_static
from pbd.ros2.tf import OBSTACLE_PREFIX, WORLD

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from cell.ros2.rig import environ
from obstacle_scene import bodies_of, obstacle_cell

LISTENER = Path(__file__).with_name("obstacle_listener.py")
EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
WALL_CELL = EXAMPLES / "cells" / "sim_sorting_wall.json"


@dataclass
class Setting:
    """A cell with three obstacles and pbd's node, on a loopback domain of its own."""

    env: dict[str, str]
    cell: Cell
    static: list[Body]
    """The scene model's static bodies: the table and the obstacles."""
    bodies: list[Body]
    """The obstacles among them."""
    node: Node

    def publish(self) -> CellBridge:
        """Start the bridge with every static body: the obstacles go out once, now (no
        update(): the scene memory is only read per tick)."""
        return CellBridge(self.node, self.cell, memory=None, obstacles=self.static)


@pytest.fixture
def setting(tmp_path: Path) -> Iterator[Setting]:
    path = obstacle_cell(tmp_path)
    cell_file, objects, _ = load_cell(path)
    cell = open_cell(cell_file, objects, path.parent)
    env = loopback.loopback_env(tmp_path / "dds", loopback.random_domain_id())
    with environ(env):
        node = Node("pbd")
    try:
        static = static_bodies(cell_file, path.parent)
        yield Setting(env, cell, static, bodies_of(cell_file, path.parent), node)
    finally:
        node.close()
        cell.close()


def test_each_obstacle_is_a_static_frame_in_world(setting: Setting) -> None:
    wanted = {OBSTACLE_PREFIX + b.name for b in setting.bodies}
    frames: dict[str, tuple[str, np.ndarray]] = {}
    arrived = threading.Event()

    def take(msg: TFMessage) -> None:
        for t in msg.transforms:
            frames[t.child_frame_id] = (t.header.frame_id, matrix_of_transform(t.transform))
        if wanted <= frames.keys():
            arrived.set()

    with environ(setting.env):
        reader = Node("tf_check")
    try:
        # subscribed first: pbd's reader loses a sample that is already there when it
        # is created (the late joiner is rclpy's, below)
        reader.subscription("/tf_static", TFMessage, take, tf_static())
        setting.publish()
        assert arrived.wait(30.0), sorted(frames)
    finally:
        reader.close()
    for body in setting.bodies:
        parent, pose = frames[OBSTACLE_PREFIX + body.name]
        assert parent == WORLD
        np.testing.assert_allclose(pose, body.pose, atol=1e-9)
    assert sorted(f for f in frames if f.startswith(OBSTACLE_PREFIX)) == sorted(wanted)
    # the bridge's own static frames are still in the one latched message
    base = next(iter(setting.cell.robot.link_poses(setting.cell.robot.home)))
    assert frames[base][0] == WORLD


def test_rclpy_reads_the_obstacles_as_latched_markers(setting: Setting) -> None:
    pytest.importorskip("rclpy", reason="the ros2-test extra is not installed (rclpy wheels)")
    pytest.importorskip("visualization_msgs", reason="no visualization_msgs wheel for rclpy")
    setting.publish()  # before rclpy joins: the array must be latched
    listener = subprocess.run(
        [sys.executable, str(LISTENER), "30"],
        env={**os.environ, **setting.env},
        capture_output=True,
        timeout=90,
        check=True,
    )
    lines = listener.stdout.decode().strip().splitlines()
    assert lines[0] == "ready"
    seen = json.loads(lines[-1])

    assert [p["type"] for p in seen["publishers"]] == ["visualization_msgs/msg/MarkerArray"]
    assert [p["durability"] for p in seen["publishers"]] == ["TRANSIENT_LOCAL"]
    assert len(seen["arrays"]) == 1
    clear, *markers = seen["arrays"][0]
    assert (clear["ns"], clear["action"]) == (OBSTACLE_NS, Marker.DELETEALL)
    assert [m["text"] for m in markers] == [b.name for b in setting.bodies]
    assert len({m["id"] for m in markers}) == len(markers)
    for marker, body in zip(markers, setting.bodies, strict=True):
        assert (marker["frame"], marker["ns"], marker["action"]) == (WORLD, OBSTACLE_NS, 0)
        x, y, z, w = marker["orientation"]
        pose = geometry.transform(geometry.quat_to_matrix(x, y, z, w), marker["position"])
        np.testing.assert_allclose(pose, body.pose, atol=1e-9)
        assert 0.0 < marker["color"][3] < 1.0  # see-through, as in the viewer
    wall, post, fixture = markers
    assert wall["type"] == Marker.CUBE
    assert wall["scale"] == pytest.approx([1.0, 0.05, 0.6])
    assert post["type"] == Marker.CYLINDER
    assert post["scale"] == pytest.approx([0.08, 0.08, 0.3])  # diameter, diameter, length
    assert fixture["type"] == Marker.MESH_RESOURCE
    assert fixture["scale"] == pytest.approx([0.001, 0.001, 0.001])
    mesh = setting.bodies[2].shape.path
    assert fixture["mesh_resource"] == mesh.resolve().as_uri()
    assert Path(fixture["mesh_resource"].removeprefix("file://")).is_file()


COMMANDS = {
    # --realtime: the run lasts its simulated minute, so it is still up when the
    # frames have arrived and Ctrl-C stops it (exit 1: stopped)
    "run": (["run", str(EXAMPLES / "sort_parts.json"), "--yes", "--realtime"], 1),
    # waiting for a handheld that never speaks: the session lasts until Ctrl-C (exit 0)
    "teach": (["teach", "--input", "ros2:/handheld", "--objects",
               str(EXAMPLES / "objects" / "parts.json")], 0),
}  # fmt: skip


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_the_commands_publish_the_cell_files_obstacles(command: str, tmp_path: Path) -> None:
    """``pbd run --ros2`` and ``pbd teach --ros2`` on the sorting cell with a wall: the
    wall is the static frame ``obstacle/wall`` at its pose and a cube on /pbd/obstacles."""
    args, stopped_code = COMMANDS[command]
    cell_file, _, _ = load_cell(WALL_CELL)
    (wall,) = [b for b in static_bodies(cell_file, WALL_CELL.parent) if b.kind == "obstacle"]
    env = loopback.loopback_env(tmp_path / "dds", loopback.random_domain_id())
    frames: dict[str, tuple[str, np.ndarray]] = {}
    arrays: list[MarkerArray] = []
    ticking = threading.Event()
    lock = threading.Lock()
    arrived = threading.Event()

    def check() -> None:
        # /tf comes from the bridge's first update, inside the command's loop: a Ctrl-C
        # from then on stops it as an operator's does (not one while it starts)
        if OBSTACLE_PREFIX + wall.name in frames and arrays and ticking.is_set():
            arrived.set()

    def take_dynamic(_msg: TFMessage) -> None:
        with lock:
            ticking.set()
            check()

    def take_tf(msg: TFMessage) -> None:
        with lock:
            for t in msg.transforms:
                frames[t.child_frame_id] = (t.header.frame_id, matrix_of_transform(t.transform))
            check()

    def take_markers(msg: MarkerArray) -> None:
        with lock:
            arrays.append(msg)
            check()

    with environ(env):
        reader = Node("obstacle_check")
    try:
        # subscribed before pbd starts: pbd's reader misses a sample already there
        reader.subscription("/tf_static", TFMessage, take_tf, tf_static())
        reader.subscription("/pbd/obstacles", MarkerArray, take_markers, latched())
        reader.subscription("/tf", TFMessage, take_dynamic, tf())
        proc = subprocess.Popen(
            [*PBD, *args, "--cell", str(WALL_CELL), "--ros2"],
            env={**os.environ, **env}, stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        )  # fmt: skip
        with reaped(proc):
            got = arrived.wait(60.0)
            _, err = interrupt(proc, 60)
    finally:
        reader.close()
    assert got, (sorted(frames), len(arrays), ticking.is_set(), err.decode()[-2000:])
    assert proc.returncode == stopped_code, err.decode()[-2000:]
    assert b"Traceback" not in err
    parent, pose = frames[OBSTACLE_PREFIX + wall.name]
    assert parent == WORLD
    np.testing.assert_allclose(pose, wall.pose, atol=1e-9)
    np.testing.assert_allclose(pose[:3, 3], (0.45, 0.2, 0.1), atol=1e-12)  # the cell file's
    clear, cube = arrays[-1].markers
    assert clear.action == Marker.DELETEALL
    assert (cube.ns, cube.type, cube.text) == (OBSTACLE_NS, Marker.CUBE, "wall")
    assert (cube.scale.x, cube.scale.y, cube.scale.z) == pytest.approx((0.4, 0.02, 0.2))
