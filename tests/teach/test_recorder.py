"""rosbag2 MCAP recording: ROS 2 types, every stream, and a readable file after kill -9."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from rosbag2_check import check_rosbag2

from pbd.teach.recorder import Recorder, read_recording
from pbd.teach.replay import replay_in_viewer
from pbd.teach.session import TeachSession
from pbd.teach.sources import ScriptSource

from .helpers import ROOT, copy_examples, sim_cell, tray_demo


def test_a_recorded_demonstration_reads_back(tmp_path):
    examples = copy_examples(tmp_path)
    cell, objects = sim_cell(examples)
    path = tmp_path / "demo.mcap"
    try:
        script = tray_demo(cell)
        source = ScriptSource(script.lines[:900], cell.clock.now)  # through the grasp and the lift
        session = TeachSession(cell, objects, source)
        cell_file = examples / "cells" / "sim_panda.json"
        rec = Recorder(path, metadata={"cell": "sim_panda.json"}, files=[cell_file])
        rec.attach(session)
        session.run_until(lambda: source.finished, 20.0)
        rec.close()
    finally:
        cell.close()
    recording = read_recording(path)
    assert recording.complete and not recording.error
    topics = recording.topics()
    ticks = topics["/joint_states"]
    assert topics["/tcp_pose"] == ticks
    assert 0.15 * ticks < topics["/gripper/joint_states"] < 0.3 * ticks  # 20 Hz of 100 Hz
    assert topics["/tactile/pressure"] > 10
    assert 0 < topics["/detections"] < 0.1 * ticks
    assert topics["/camera/image/compressed"] == topics["/camera/camera_info"] > 0
    assert topics["/tf_static"] == 1
    # /tf: the TCP every tick, plus each camera frame and each perception cycle's objects
    assert topics["/tf"] == ticks + topics["/camera/image/compressed"] + sum(
        bool(m.data.detections) for m in recording.on("/detections")
    )
    assert {m.data.name for m in recording.on("/teach/keyframes")} == {
        "pre_grasp",
        "grasp",
        "post_grasp",
    }
    grasp_kf = next(m.data for m in recording.on("/teach/keyframes") if m.data.name == "grasp")
    assert grasp_kf.relative_frame == "object" and grasp_kf.instance == "wafer_tray#1"
    assert grasp_kf.relative.position.z == pytest.approx(0.013, abs=1e-3)
    kinds = [m.data.kind for m in recording.on("/teach/events")]
    assert "contact" in kinds and "pressure" in kinds
    assert recording.on("/teach/events")[0].schema == "pbd_msgs/msg/Event"
    js = recording.on("/joint_states")[-1]
    assert js.schema == "sensor_msgs/msg/JointState" and len(js.data.position) == 7
    assert np.allclose(js.data.position, session.cell.arm.q, atol=1e-6)
    pressures = [m.data.fluid_pressure for m in recording.on("/tactile/pressure")]
    assert max(pressures) > 10_000
    det = recording.on("/detections")[0].data.detections
    tray = next(d for d in det if d.id == "wafer_tray#1")
    assert tray.results[0].hypothesis.class_id == "wafer_tray"
    assert tray.bbox.size.x == pytest.approx(0.12)
    frames = {t.child_frame_id for m in recording.on("/tf") for t in m.data.transforms}
    assert {"tcp", "camera_optical", "wafer_tray#1"} <= frames
    image = recording.on("/camera/image/compressed")[0].data
    assert image.format == "jpeg" and bytes(image.data[:2]) == b"\xff\xd8"
    info = recording.on("/camera/camera_info")[0].data
    assert (info.width, info.height) == (cell.camera.model.width, cell.camera.model.height)
    assert recording.metadata["cell"] == "sim_panda.json"
    assert recording.attachments["sim_panda.json"] == cell_file.read_bytes()
    counts = check_rosbag2(path)  # rosbags and the mcap package open it and agree
    assert counts == topics
    # replay: the recorded joints and fingers drive a fresh (display-only) cell
    replica, _ = sim_cell(examples)
    try:
        redraws = []
        shown = replay_in_viewer(
            recording, replica, lambda: redraws.append(replica.arm.q.copy()), sleep=lambda s: None
        )
    finally:
        replica.close()
    assert shown == ticks == len(redraws)
    assert np.allclose(redraws[-1], js.data.position)
    assert replica.gripper.width == recording.on("/gripper/joint_states")[-1].data.position[0]


WRITER = """
import sys, time
from pathlib import Path
import numpy as np
import pytest
from pbd.teach.recorder import Recorder
rec = Recorder(Path(sys.argv[1]))
print("ready", flush=True)
t = 0.0
while True:
    # the joint positions carry the wall clock (CLOCK_MONOTONIC is shared by processes)
    rec.write_joints(t, ["j%d" % i for i in range(7)], np.full(7, time.monotonic()), np.zeros(7))
    rec.write_tcp(t, np.eye(4))
    t += 0.002
    time.sleep(0.002)
"""


def test_kill_9_mid_recording_loses_at_most_the_last_second(tmp_path):
    path = tmp_path / "killed.mcap"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "-c", WRITER, str(path)], env=env, stdout=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout.readline().strip() == "ready"
        time.sleep(2.0)
    finally:
        killed_at = time.monotonic()
        proc.send_signal(signal.SIGKILL)
        proc.wait(5)
    recording = read_recording(path)
    assert not recording.complete  # no summary: it was killed
    assert check_rosbag2(path) == recording.topics()  # still opens in rosbags and mcap
    joints = recording.on("/joint_states")
    assert len(joints) > 100
    assert joints[-1].data.position[0] >= killed_at - 1.0
    stamps = [m.log_time_ns for m in joints]
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)


def test_camera_frames_can_be_left_out_of_a_recording(tmp_path):
    """``camera_hz=0``: no image, the detections and everything else still recorded."""
    examples = copy_examples(tmp_path)
    cell, objects = sim_cell(examples)
    path = tmp_path / "lean.mcap"
    try:
        script = tray_demo(cell)
        source = ScriptSource(script.lines[:300], cell.clock.now)
        session = TeachSession(cell, objects, source)
        rec = Recorder(path, camera_hz=0)
        rec.attach(session)
        session.run_until(lambda: source.finished, 10.0)
        rec.close()
    finally:
        cell.close()
    topics = read_recording(path).topics()
    assert topics.get("/camera/image/compressed", 0) == 0 and topics["/detections"] > 0
    with pytest.raises(ValueError, match="camera_hz"):
        Recorder(tmp_path / "bad.mcap", camera_hz=-1)


def test_a_camera_with_depth_records_its_points(tmp_path):
    """``camera.depth``: each recorded frame also gives ``/camera/depth/points``, a
    PointCloud2 a third-party reader decodes, its points on the table and the trays."""
    import json

    examples = copy_examples(tmp_path)
    cell_path = examples / "cells" / "sim_panda.json"
    doc = json.loads(cell_path.read_text())
    doc["camera"]["depth"] = True
    cell_path.write_text(json.dumps(doc))
    cell, objects = sim_cell(examples)
    path = tmp_path / "depth.mcap"
    try:
        script = tray_demo(cell)
        source = ScriptSource(script.lines[:60], cell.clock.now)
        session = TeachSession(cell, objects, source)
        rec = Recorder(path)
        rec.attach(session)
        session.run_until(lambda: source.finished, 2.0)
        rec.close()
    finally:
        cell.close()
    recording = read_recording(path)
    clouds = recording.on("/camera/depth/points")
    assert len(clouds) == len(recording.on("/camera/image/compressed")) > 0
    msg = clouds[0].data
    assert [f.name for f in msg.fields] == ["x", "y", "z", "intensity"]
    points = np.frombuffer(bytes(msg.data), "<f4").reshape(-1, 4)
    assert len(points) == msg.width == 120 * 160 and msg.header.frame_id == "world"
    assert np.median(np.abs(points[:, 2])) < 0.001  # mostly the table
    check_rosbag2(path)
