"""``pbd run --record``: the run as rosbag2 MCAP, as teach records (checked by rosbags)."""

from __future__ import annotations

from rosbag2_check import check_rosbag2
from typer.testing import CliRunner

from pbd.cli import app
from pbd.teach.recorder import read_recording

from .helpers import copy_examples


def test_a_recorded_run_holds_every_stream_and_its_events(tmp_path):
    examples = copy_examples(tmp_path)
    path = tmp_path / "run.mcap"
    task, cell = examples / "wafer_tray_stacking.json", examples / "cells" / "sim_panda.json"
    result = CliRunner().invoke(app, ["run", str(task), "--cell", str(cell), "--record", str(path)])
    assert result.exit_code == 0, result.output
    recording = read_recording(path)
    assert recording.complete and not recording.error
    topics = recording.topics()
    assert check_rosbag2(path) == topics  # rosbags and the mcap package agree
    for topic in (
        "/joint_states", "/tcp_pose", "/tf", "/tf_static", "/gripper/joint_states",
        "/tactile/pressure", "/detections", "/camera/image/compressed", "/camera/camera_info",
        "/task/events",
    ):  # fmt: skip
        assert topics.get(topic, 0) > 0, (topic, topics)
    events = [m.data for m in recording.on("/task/events")]
    kinds = [e.kind for e in events]
    assert kinds[0] == "run_started" and kinds[-1] == "run_finished"
    assert events[-1].message == "success"
    placed = [e for e in events if e.kind == "placement"]
    assert len(placed) == 3 and {v.key for v in placed[0].values} >= {"object", "error_m"}
    grasps = [e for e in events if e.kind == "step_succeeded" and e.label.startswith("Grasp ")]
    assert len(grasps) == 3 and all(e.step.startswith("/steps/") for e in grasps)
    assert set(recording.attachments) == {"wafer_tray_stacking.json", "sim_panda.json"}
