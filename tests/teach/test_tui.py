"""The terminal interface, driven like a person would: through tmux keys and the screen."""

from __future__ import annotations

import os
import shlex
import shutil
import sys

import pytest
from tmux_driver import Tmux

from .helpers import ROOT, copy_examples

pytestmark = pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed")


def test_keyboard_teaching_records_a_keyframe(tmp_path):
    copy_examples(tmp_path)
    cli = f"{shlex.quote(sys.executable)} -c 'from pbd.cli import main; main()'"
    command = (
        f"env PYTHONPATH={shlex.quote(str(ROOT))} OPENBLAS_NUM_THREADS=1 {cli} teach "
        "--cell examples/cells/sim_panda.json --objects examples/objects/trays.json "
        "--input keyboard --record demo.mcap; echo EXIT=$?; sleep 30"
    )
    tmux = Tmux(command, tmp_path)
    try:
        tmux.wait_for("mode HOLD")
        start = tmux.wait_for("object in view: wafer_tray#")
        assert "z   486.9 mm" in start  # the home pose
        assert "[ ] pre_grasp" in tmux.screen()
        tmux.keys(" ")
        tmux.wait_for("clutch ENGAGED")
        tmux.keys("+", "r", "r", "r")  # speed level 2: 20 mm per press, up
        tmux.wait_for("mode TELEOP")
        tmux.wait_for("z   546.9 mm")  # 60 mm up, settled
        tmux.keys("1")
        screen = tmux.wait_for("[x] pre_grasp")
        assert "keyframe      pre_grasp captured against wafer_tray#" in screen
        assert "missing: grasp, post_grasp" in screen
        tmux.keys("q")
        tmux.wait_for("EXIT=0")
    finally:
        tmux.close()
    assert os.path.getsize(tmp_path / "demo.mcap") > 0
