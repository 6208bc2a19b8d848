"""The terminal interface, driven like a person would: through tmux keys and the screen."""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
import time
import uuid

import pytest

from .helpers import ROOT, copy_examples

pytestmark = pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed")


class Tmux:
    """One private tmux server (its own socket) running one command."""

    def __init__(self, command: str, cwd) -> None:
        self.socket = f"pbd-teach-{uuid.uuid4().hex[:8]}"
        self._run("new-session", "-d", "-s", "t", "-x", "130", "-y", "40", "-c", str(cwd), command)

    def _run(self, *args: str) -> str:
        out = subprocess.run(
            ["tmux", "-L", self.socket, *args], capture_output=True, text=True, timeout=10
        )
        return out.stdout

    def keys(self, *keys: str) -> None:
        for key in keys:
            self._run("send-keys", "-t", "t", "-l", key)
            time.sleep(0.05)

    def screen(self) -> str:
        return self._run("capture-pane", "-p", "-t", "t")

    def wait_for(self, text: str, timeout: float = 45.0) -> str:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            screen = self.screen()
            if text in screen:
                return screen
            time.sleep(0.1)
        raise AssertionError(f"{text!r} never appeared; screen:\n{self.screen()}")

    def alive(self) -> bool:
        return "t" in self._run("list-sessions", "-F", "#{session_name}").split()

    def close(self) -> None:
        self._run("kill-server")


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
