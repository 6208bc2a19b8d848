"""SpaceMouse: the device's HID report bytes through a FIFO (as hidraw delivers them)."""

from __future__ import annotations

import os

import numpy as np
import pytest

from pbd.teach import buttons as B
from pbd.teach.spacemouse import SpaceMouseSource, report


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


@pytest.fixture
def fifo(tmp_path):
    path = tmp_path / "hidraw0"
    os.mkfifo(path)
    return path


def test_deflection_is_velocity_deadman_engages_button_captures(fifo):
    clock = Clock()
    src = SpaceMouseSource(str(fifo), clock, max_linear=0.1, full_scale=350)
    writer = os.open(fifo, os.O_WRONLY)
    try:
        assert src.read().engaged is False
        # deadman held, push forward (raw -y) at full scale, a twist about z (raw -rz)
        os.write(writer, report(3, 0b01) + report(1, 0, -350, 0) + report(2, 0, 0, -175))
        s = src.read()
        assert s.engaged and not s.buttons
        clock.t = 0.5
        s = src.read()
        assert np.allclose(s.pose[:3, 3], (0.05, 0.0, 0.0))  # 0.1 m/s for 0.5 s along +x
        angle = np.arctan2(s.pose[1, 0], s.pose[0, 0])
        assert angle == pytest.approx(0.125)  # half of 0.5 rad/s for 0.5 s
        # inside the deadband: still; button 1 pressed once -> next keyframe
        os.write(writer, report(1, 5, -8, 3) + report(2, 0, 0, 0) + report(3, 0b11))
        s = src.read()
        clock.t = 1.0
        assert s.buttons == {B.NEXT_KEYFRAME}
        s2 = src.read()
        assert np.allclose(s2.pose, s.pose) and not s2.buttons
        # deadman released: paused; garbage bytes are skipped, not fatal
        os.write(writer, b"\x7f" + report(3, 0))
        assert src.read().engaged is False and src.bad_reports == 1
    finally:
        os.close(writer)
        src.close()


def test_wireless_reports_carry_translation_and_rotation(fifo):
    clock = Clock()
    src = SpaceMouseSource(str(fifo), clock, wireless=True, max_linear=0.2, max_angular=1.0)
    writer = os.open(fifo, os.O_WRONLY)
    try:
        os.write(writer, report(1, 350, 0, -350, 0, 0, 0))  # right and up
        src.read()
        clock.t = 0.1
        s = src.read()
        assert np.allclose(s.pose[:3, 3], (0.0, -0.02, 0.02))
    finally:
        os.close(writer)
        src.close()
