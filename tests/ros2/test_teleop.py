"""The teach input source ``ros2:NS`` fed by rclpy: pose, clutch and a button press."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cyclonedds", reason="the ros2 extra is not installed: pip install 'pbd[ros2]'")
pytest.importorskip("rclpy", reason="the ros2-test extra is not installed (rclpy wheels)")

from pbd import geometry
from pbd.ros2 import loopback
from pbd.ros2.node import Node
from pbd.ros2.teleop import HandheldSource

HANDHELD = Path(__file__).with_name("handheld.py")


def test_a_handheld_on_ros2_gives_its_pose_clutch_and_buttons(tmp_path: Path) -> None:
    env = loopback.loopback_env(tmp_path / "dds", loopback.random_domain_id())
    peer = subprocess.Popen(
        [sys.executable, str(HANDHELD), "6"],
        env={**os.environ, **env},
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
    )
    try:
        assert peer.stdout.readline().strip() == b"ready"
        with Node("pbd_teach", env={**os.environ, **env}) as node:
            source = HandheldSource(node, "/handheld")
            samples, saves = [], 0
            deadline = time.monotonic() + 20.0
            while time.monotonic() < deadline and peer.poll() is None:
                sample = source.read()
                if sample is not None:
                    samples.append(sample)
                    saves += "save" in sample.buttons
                time.sleep(0.01)
    finally:
        peer.kill()
        peer.wait()
    assert samples, "no pose arrived"
    expected = geometry.transform(geometry.axis_angle((0, 0, 1), np.pi / 2), (0.1, 0.2, 0.3))
    assert np.allclose(samples[-1].pose, expected, atol=1e-12)
    assert samples[-1].stamp == 7.5
    first = next(i for i, s in enumerate(samples) if s.engaged)  # the first Joy arrived
    assert all(s.engaged for s in samples[first:])
    assert saves == 1  # one press, reported once
    assert source.read() is None  # nothing new: silence (the input timeout holds the arm)
