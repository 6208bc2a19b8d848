"""A depth frame's points on ROS 2: ``/pbd/camera/points`` as a ``sensor_msgs/PointCloud2``
that rclpy (the sensor_msgs wheel) decodes, in the world frame; and the CLI's cloud of a
simulated camera with depth."""

from __future__ import annotations

import itertools
import json
import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cyclonedds", reason="the ros2 extra is not installed: pip install 'pbd[ros2]'")

from pbd.bt.engine import load_cell
from pbd.cell.registry import open_cell
from pbd.perception.scene_memory import SceneMemory
from pbd.ros2 import loopback
from pbd.ros2.cell_bridge import CellBridge
from pbd.ros2.node import Node

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from cell.ros2.rig import environ

LISTENER = Path(__file__).with_name("points_listener.py")
EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def test_rclpy_reads_the_depth_points(tmp_path: Path) -> None:
    pytest.importorskip("rclpy", reason="the ros2-test extra is not installed (rclpy wheels)")
    pytest.importorskip("sensor_msgs", reason="no sensor_msgs wheel for rclpy")
    from pbd.cli.ros2 import depth_cloud

    cell_path = tmp_path / "cell.json"
    doc = json.loads((EXAMPLES / "cells" / "sim_panda.json").read_text())
    doc["camera"]["depth"] = True
    doc["objects"] = [{"include": str(EXAMPLES / "objects" / "trays.json")}]
    doc.pop("$schema")
    cell_path.write_text(json.dumps(doc))
    cell_file, objects, _ = load_cell(cell_path)
    cell = open_cell(cell_file, objects, tmp_path)
    env = loopback.loopback_env(tmp_path / "dds", loopback.random_domain_id())
    with environ(env):
        node = Node("pbd")

    class Eyes:
        last_frame = cell.camera.capture()

    cloud = depth_cloud(Eyes, cell.camera)
    _, points, grey = cloud()
    assert len(points) == 120 * 160 and np.median(np.abs(points[:, 2])) < 0.001
    listener = subprocess.Popen(
        [sys.executable, str(LISTENER), "60"], env={**os.environ, **env},
        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )  # fmt: skip
    try:
        assert listener.stdout.readline().strip() == b"ready"
        frames = itertools.count()

        def stream():  # a new frame each second of its stamps, as a camera gives them
            _, p, g = cloud()
            return float(next(frames)), p, g

        bridge = CellBridge(node, cell, SceneMemory(), cloud=stream)
        done = threading.Event()

        def publish() -> None:  # ticks until rclpy has one
            while not done.wait(0.2):
                bridge.update()

        threading.Thread(target=publish, daemon=True).start()
        out, _ = listener.communicate(timeout=90)
        done.set()
    finally:
        if listener.poll() is None:
            listener.kill()
        node.close()
        cell.close()
    [received] = json.loads(out.decode().strip().splitlines()[-1])["clouds"]
    assert received["frame"] == "world" and received["height"] == 1
    assert received["fields"] == [["x", 0, 7, 1], ["y", 4, 7, 1], ["z", 8, 7, 1],
                                  ["intensity", 12, 7, 1]]  # fmt: skip
    got = np.array(received["points"])
    assert received["width"] == len(got) == len(points)
    np.testing.assert_allclose(got[:, :3], points, atol=1e-6)
    np.testing.assert_array_equal(got[:, 3], grey)
