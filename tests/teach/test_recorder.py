"""MCAP recording: ROS 2 types, every stream, and a readable file after kill -9."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np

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
        rec = Recorder(path, metadata={"cell": "sim_panda.json"})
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
    assert {m.data["name"] for m in recording.on("/teach/keyframes")} == {
        "pre_grasp",
        "grasp",
        "post_grasp",
    }
    kinds = [m.data["kind"] for m in recording.on("/teach/events")]
    assert "contact" in kinds and "pressure" in kinds
    js = recording.on("/joint_states")[-1]
    assert js.schema == "sensor_msgs/msg/JointState" and len(js.data.position) == 7
    assert np.allclose(js.data.position, session.cell.arm.q, atol=1e-6)
    pressures = [m.data.fluid_pressure for m in recording.on("/tactile/pressure")]
    assert max(pressures) > 10_000
    det = recording.on("/detections")[0].data.transforms
    assert "wafer_tray#1" in {t.child_frame_id for t in det}
    assert recording.metadata["cell"] == "sim_panda.json"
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
    joints = recording.on("/joint_states")
    assert len(joints) > 100
    assert joints[-1].data.position[0] >= killed_at - 1.0
    stamps = [m.log_time_ns for m in joints]
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)
