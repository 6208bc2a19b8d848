"""The terminal interface, driven like a person would: through tmux keys and the screen."""

from __future__ import annotations

import json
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


def test_a_part_taught_from_scratch_with_the_assist_keys_gives_a_task_that_runs(tmp_path):
    """From scratch (the tray's grasp and places left out), no survey, a perceive pressed
    while carrying: 18 presses, and the task written at the end runs on the sim cell."""
    copy_examples(tmp_path)
    cli = f"{shlex.quote(sys.executable)} -c 'from pbd.cli import main; main()'"
    command = (
        f"env PYTHONPATH={shlex.quote(str(ROOT))} OPENBLAS_NUM_THREADS=1 {cli} teach "
        "--cell examples/cells/sim_panda.json --objects examples/objects/trays.json "
        "--input keyboard --from-scratch wafer_tray --task-out demo.json; "
        "echo EXIT=$?; sleep 30"
    )
    steps = [
        (" ", "clutch ENGAGED"),
        ("b", "arrived       above wafer_tray#2 (pre-grasp)"),
        ("1", "[x] pre_grasp"),
        ("x", "arrived       down to grasp wafer_tray#2"),
        ("2", "[x] grasp"),
        ("c", "holding at"),
        ("b", "arrived       up with wafer_tray#2"),
        ("3", "[x] post_grasp"),
        ("p", "nothing in view but the held wafer_tray#2"),
        ("t", "arrived       above wafer_tray#1 with wafer_tray#2 (pre-place)"),
        ("4", "[x] pre_place"),
        ("x", "arrived       down onto wafer_tray#1 (place)"),
        ("5", "[x] place"),
        ("v", "released wafer_tray#2 on wafer_tray#1"),
        ("t", "arrived       up from the release"),
        ("6", "[x] post_place"),
        ("S", "saved         wafer_tray"),
        ("q", "dry run: ran to the end"),
    ]
    tmux = Tmux(command, tmp_path)
    try:
        tmux.wait_for("object in view: wafer_tray#2")
        for key, shows in steps:
            tmux.keys(key)
            tmux.wait_for(shows)
        screen = tmux.wait_for("EXIT=0")
    finally:
        tmux.close()
    assert "dry run: ran to the end" in screen
    task = json.loads((tmp_path / "demo.json").read_text())
    assert [s["type"] for s in task["steps"]] == ["Move", "Perceive", "Grasp", "Place"]
    assert task["steps"][1]["objects"] == ["wafer_tray#2", "wafer_tray#1"]
    assert len(steps) <= 30
