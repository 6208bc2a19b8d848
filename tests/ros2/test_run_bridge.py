"""A pbd run on ROS 2, read by rclpy (Fast DDS) and by a TF reader: names, types, QoS,
joint states, events, and TF frames equal to the scene memory and the running step's
targets."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cyclonedds", reason="the ros2 extra is not installed: pip install 'pbd[ros2]'")
pytest.importorskip("rclpy", reason="the ros2-test extra is not installed (rclpy wheels)")

from pbd.bt.engine import Engine
from pbd.ros2 import loopback
from pbd.ros2.node import Node
from pbd.ros2.run_bridge import RunBridge
from pbd.ros2.tf import CAMERA_FRAME, TAUGHT_PREFIX, WORLD

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
LISTENER = Path(__file__).with_name("listener.py")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from cell.ros2.rig import environ  # noqa: E402
from ros2.tf_reader import TfReader  # noqa: E402


def test_a_run_is_on_ros2_as_rclpy_and_tf_see_it(tmp_path: Path) -> None:
    env = loopback.loopback_env(tmp_path / "dds", loopback.random_domain_id())
    listener = subprocess.Popen(
        [sys.executable, str(LISTENER), "120"],
        env={**os.environ, **env},
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
    )
    try:
        assert listener.stdout.readline().strip() == b"ready"
        with environ(env):
            node = Node("pbd")
            reader_node = Node("tf_check")
        tf = TfReader(reader_node)
        engine = Engine.load(
            EXAMPLES / "wafer_tray_stacking.json",
            EXAMPLES / "cells" / "sim_panda.json",
            auto_confirm=True,
        )
        with engine:
            bridge = RunBridge(node, engine)
            # discovery first: rclpy only sees the events published once it has matched
            deadline = time.monotonic() + 30.0
            while bridge.event_subscribers() < 1 and time.monotonic() < deadline:
                time.sleep(0.01)
            while len(engine.memory.instances()) < 3 and not engine.finished:
                engine.tick()
                bridge.update()
            while "grasp" not in engine.target_frames() and not engine.finished:
                engine.tick()
                bridge.update()
            for _ in range(10):  # the arm on its way to the first tray's pre-grasp
                engine.tick()
                bridge.update()
            targets = engine.target_frames()
            engine.stop()
            bridge.update()
            estimates = {e.instance_id: e for e in engine.memory.instances()}
            q = engine.cell.arm.state().q.copy()
            camera, tcp = engine.cell.camera.pose(), engine.cell.arm.tcp_pose()
            tree = engine.ascii_tree()
            taught = [TAUGHT_PREFIX + name for name in targets]
            for _ in range(100):  # let the last TF arrive
                if all(i in tf.frames for i in [*estimates, *taught]):
                    break
                threading.Event().wait(0.05)
        out, _ = listener.communicate(b"", timeout=60)
    finally:
        if listener.poll() is None:
            listener.kill()
    node.close()
    reader_node.close()
    seen = json.loads(out.decode().strip().splitlines()[-1])

    # the ROS graph, as rclpy sees it
    assert "pbd" in seen["nodes"]
    assert seen["topics"]["/tf"] == ["tf2_msgs/msg/TFMessage"]
    assert seen["topics"]["/tf_static"] == ["tf2_msgs/msg/TFMessage"]
    assert seen["topics"]["/joint_states"] == ["sensor_msgs/msg/JointState"]
    assert seen["topics"]["/pbd/events"] == ["std_msgs/msg/String"]
    assert [p["durability"] for p in seen["tf_static"]] == ["TRANSIENT_LOCAL"]
    assert [p["reliability"] for p in seen["tf"]] == ["RELIABLE"]
    # joint states and events, decoded by rclpy
    last = seen["joint_states"][-1]
    assert last["name"] == engine.cell.robot.joint_names
    assert np.allclose(last["position"], q, atol=1e-12)
    kinds = [json.loads(e)["kind"] for e in seen["events"]]
    assert kinds[0] == "run_started" and "stopped" in kinds and kinds[-1] == "run_finished"
    objects = {o["instance"]: o for o in json.loads(seen["objects"])}
    assert set(objects) == set(estimates)
    for iid, e in estimates.items():
        assert objects[iid]["confidence"] == pytest.approx(e.confidence, abs=1e-12)
    assert seen["tree"] == tree
    # TF equals the scene memory and the robot's kinematics
    for iid, e in estimates.items():
        parent, pose = tf.frames[iid]
        assert parent == WORLD
        assert np.allclose(pose, e.pose, atol=1e-9)
    # the running Grasp's targets: the taught frames resolved at the perceived tray
    assert set(targets) == {"object", "pre_grasp", "grasp", "post_grasp"}
    tray = next(e for e in estimates.values() if np.allclose(e.pose, targets["object"]))
    grasp = engine.ctx.objects[tray.object_type].grasp
    for name, pose in targets.items():
        parent, seen_pose = tf.frames[TAUGHT_PREFIX + name]
        assert parent == WORLD
        assert np.allclose(seen_pose, pose, atol=1e-9), name
    assert np.allclose(targets["grasp"], tray.pose @ grasp.grasp.matrix(), atol=1e-12)
    links = engine.cell.robot.link_poses(q)
    base = next(iter(links))
    assert tf.static[base][0] == WORLD
    assert tf.static[CAMERA_FRAME][0] == engine.cell.camera.mount.frame
    for name, pose in links.items():
        if name != base:
            assert np.allclose(tf.frames[name][1], pose, atol=1e-9), name
    # the camera's chain is whole: world -> base link -> ... -> its mount frame -> optical
    mount, base_T_mount = tf.frames[engine.cell.camera.mount.frame]
    assert mount == base
    chain = tf.static[base][1] @ base_T_mount @ tf.static[CAMERA_FRAME][1]
    assert np.allclose(chain, camera, atol=1e-9)
    tcp_parent, base_T_tcp = tf.frames[engine.cell.robot.tcp_frame]
    assert tcp_parent == base
    assert np.allclose(tf.static[base][1] @ base_T_tcp, tcp, atol=1e-9)
