"""``pbd teach --ros2 --input ros2:/handheld`` driven by rclpy: a whole session taught
from PoseStamped + Joy messages gives a library that validates, and the taught frames
are on /tf while it runs."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

pytest.importorskip("cyclonedds", reason="the ros2 extra is not installed: pip install 'pbd[ros2]'")
pytest.importorskip("rclpy", reason="the ros2-test extra is not installed (rclpy wheels)")

from interruptible import PBD

from pbd import geometry
from pbd.cli import app
from pbd.ros2 import loopback
from pbd.ros2.node import Node
from pbd.ros2.tf import TAUGHT_PREFIX, WORLD

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from cell.ros2.rig import environ
from ros2.tf_reader import TfReader
from teach.helpers import TAUGHT_GRASP, copy_examples, sim_cell, tray_demo

DRIVER = Path(__file__).with_name("teach_driver.py")


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    """One session: rclpy shows the tray's grasp (survey, perceive, pre-grasp, grasp,
    close, post-grasp, save); a TF reader listens throughout."""
    tmp = tmp_path_factory.mktemp("teach_ros2")
    examples = copy_examples(tmp)
    cell, _ = sim_cell(examples)
    try:
        tray = cell.truth.pose("wafer_tray#1")
        script = tray_demo(cell, place=False).write(tmp / "demo.jsonl")
    finally:
        cell.close()
    env = {**os.environ, **loopback.loopback_env(tmp / "dds", loopback.random_domain_id())}
    library = examples / "objects" / "trays.json"
    teach = subprocess.Popen(
        [*PBD, "teach", "--ros2", "--input", "ros2:/handheld", "--json",
         "--cell", str(examples / "cells" / "sim_panda.json"), "--objects", str(library)],
        env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )  # fmt: skip
    driver = subprocess.Popen(
        [sys.executable, str(DRIVER), str(script), "120"],
        env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        with environ(env):
            reader_node = Node("tf_check")
        with reader_node:
            tf = TfReader(reader_node)
            assert driver.stdout.readline().strip() == b"ready"
            played = json.loads(driver.communicate(timeout=150)[0].decode().splitlines()[-1])
            time.sleep(0.2)  # the last frames in flight
            frames = tf.snapshot()
        teach.send_signal(signal.SIGINT)  # the operator ends the session
        out, err = teach.communicate(timeout=60)
    finally:
        for process in (driver, teach):
            if process.poll() is None:
                process.kill()
                process.wait()
    return {
        "played": played, "frames": frames, "tray": tray, "library": library,
        "code": teach.returncode, "out": out.decode(), "err": err.decode(),
    }  # fmt: skip


def test_a_session_driven_by_rclpy_teaches_a_grasp_that_validates(session) -> None:
    played = session["played"]
    assert "error" not in played, (played["error"], played["events"], session["err"])
    assert session["code"] == 0, session["err"]
    assert "ros2: /pbd_teach listening to /handheld/pose and /handheld/joy" in session["err"]
    report = json.loads(session["out"][session["out"].index("{") :])
    assert [a["kind"] for a in report["actions"]] == ["perceive", "grasp"]
    assert report["keyframes"] == ["grasp", "post_grasp", "pre_grasp"]
    assert [p["button"] for p in played["presses"]] == [
        "perceive", "keyframe", "keyframe", "close", "keyframe", "save"
    ]  # fmt: skip
    result = CliRunner().invoke(app, ["validate", str(session["library"])])
    assert result.exit_code == 0, result.output
    lib = json.loads(session["library"].read_text())
    grasp = next(o for o in lib["objects"] if o["name"] == "wafer_tray")["grasp"]
    # a stalled stream re-latches the clutch (the arm then lags the controller for good)
    stalls = [e for e in played["events"] if e["kind"] in ("hold", "jump_rejected", "relatched")]
    for name, shown in TAUGHT_GRASP.items():  # object_T_tcp the handheld steered to
        taught = grasp[name]
        assert taught["frame"] == "object"
        position = [taught["position"][k] for k in "xyz"]
        assert np.allclose(position, shown[:3, 3], atol=0.002), (name, position, stalls)
        q = taught["orientation"]
        rotation = geometry.quat_to_matrix(q["x"], q["y"], q["z"], q["w"])
        assert geometry.rotation_angle(rotation, shown[:3, :3]) < 0.01, name


def test_the_taught_frames_are_on_tf_and_in_the_ros_graph(session) -> None:
    played, frames = session["played"], session["frames"]
    assert "pbd_teach" in played["nodes"]
    assert played["topics"]["/tf"] == ["tf2_msgs/msg/TFMessage"]
    assert played["topics"]["/joint_states"] == ["sensor_msgs/msg/JointState"]
    assert [p["reliability"] for p in played["tf"]] == ["RELIABLE"]
    assert [p["durability"] for p in played["tf_static"]] == ["TRANSIENT_LOCAL"]
    taught = {k[len(TAUGHT_PREFIX) :]: v for k, v in frames.items() if k.startswith(TAUGHT_PREFIX)}
    assert set(taught) == {"object", "pre_grasp", "grasp", "post_grasp"}
    assert all(parent == WORLD for parent, _ in taught.values())
    # the object taught against, as perceived (the sim's truth to perception's accuracy)
    world_T_object = taught["object"][1]
    assert np.allclose(world_T_object[:3, 3], session["tray"][:3, 3], atol=0.002)
    assert "wafer_tray#1" in frames  # the scene memory's instance beside it
    assert frames["tcp"][0] == "panda_link0"  # and the TCP, from the robot's base link
    lib = json.loads(session["library"].read_text())
    grasp = next(o for o in lib["objects"] if o["name"] == "wafer_tray")["grasp"]
    for name in ("pre_grasp", "grasp", "post_grasp"):
        object_T_tcp = geometry.invert(world_T_object) @ taught[name][1]
        saved = [grasp[name]["position"][k] for k in "xyz"]  # aligned by at most 1 cm
        assert np.allclose(object_T_tcp[:3, 3], saved, atol=0.002), name
        assert np.allclose(object_T_tcp[:3, 3], TAUGHT_GRASP[name][:3, 3], atol=0.002), name


def test_a_namespace_that_is_not_absolute_is_a_usage_error(tmp_path: Path) -> None:
    examples = copy_examples(tmp_path)
    with environ(loopback.loopback_env(tmp_path / "dds", loopback.random_domain_id())):
        result = CliRunner().invoke(
            app,
            ["teach", "--ros2", "--input", "ros2:handheld",
             "--cell", str(examples / "cells" / "sim_panda.json"),
             "--objects", str(examples / "objects" / "trays.json")],
        )  # fmt: skip
    assert result.exit_code == 2, result.output
    assert "expected a namespace such as /handheld, found 'handheld'" in result.output
    assert "Traceback" not in result.output
