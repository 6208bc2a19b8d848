"""``pbd run``'s operator: Confirm steps answered with keys in a real terminal (tmux),
pause / resume / stop keys, and a Confirm with nobody to answer it failing at once."""

from __future__ import annotations

import json
import shlex
import shutil
import sys
import time
from pathlib import Path

import pytest
from examples_copy import copy_examples_to
from tmux_driver import Tmux
from typer.testing import CliRunner

from pbd.cli import app

ROOT = Path(__file__).resolve().parents[1]
CELL = "examples/cells/sim_panda.json"
needs_tmux = pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed")


def ask_task(root: Path) -> Path:
    """A task that asks first (a named Confirm), then moves home."""
    copy_examples_to(root / "examples")
    task = root / "ask.json"
    steps = [
        {"type": "Confirm", "name": "door check", "message": "Door closed?", "timeout": 600},
        {"type": "Move", "configuration": "home"},
    ]
    task.write_text(json.dumps({"schema_version": 1, "kind": "task", "name": "ask",
                                "steps": steps}, indent=2))  # fmt: skip
    return task


def run_in_tmux(root: Path) -> Tmux:
    cli = f"{shlex.quote(sys.executable)} -c 'from pbd.cli import main; main()'"
    return Tmux(
        f"env PYTHONPATH={shlex.quote(str(ROOT))} OPENBLAS_NUM_THREADS=1 {cli} run ask.json "
        f"--cell {CELL}; echo EXIT=$?; sleep 30",
        root,
    )


@needs_tmux
def test_y_answers_the_confirm_and_the_run_succeeds(tmp_path: Path) -> None:
    ask_task(tmp_path)
    tmux = run_in_tmux(tmp_path)
    try:
        screen = tmux.wait_for("? Door closed?")
        assert "y yes" in screen and "s stop" in screen  # the keys, on the status line
        tmux.keys("p")
        tmux.wait_for("PAUSED (terminal key p)")
        tmux.keys("p")
        tmux.wait_for("resumed (terminal key p)")
        tmux.keys("y")
        screen = tmux.wait_for("EXIT=")
    finally:
        tmux.close()
    assert "answered yes (terminal key y)" in screen
    assert "SUCCESS: ask.json on sim_panda" in screen
    assert "EXIT=0" in screen


@needs_tmux
def test_n_fails_the_run_naming_the_step(tmp_path: Path) -> None:
    ask_task(tmp_path)
    tmux = run_in_tmux(tmp_path)
    try:
        tmux.wait_for("? Door closed?")
        tmux.keys("n")
        screen = tmux.wait_for("EXIT=")
    finally:
        tmux.close()
    assert "FAIL door check (/steps/0): the operator answered no to 'Door closed?'" in screen
    assert "step door check (/steps/0): the operator answered no" in screen
    assert "EXIT=1" in screen


@needs_tmux
def test_s_stops_the_run_with_exit_1(tmp_path: Path) -> None:
    ask_task(tmp_path)
    tmux = run_in_tmux(tmp_path)
    try:
        tmux.wait_for("? Door closed?")
        tmux.keys("s")
        screen = tmux.wait_for("EXIT=")
    finally:
        tmux.close()
    assert "STOPPED: ask.json on sim_panda" in screen
    assert "stopped by the operator (terminal key s)" in screen
    assert "EXIT=1" in screen


def test_without_a_terminal_or_yes_a_confirm_fails_at_once(tmp_path: Path) -> None:
    task = ask_task(tmp_path)
    start = time.monotonic()
    result = CliRunner().invoke(app, ["run", str(task), "--cell", str(tmp_path / CELL)])
    elapsed = time.monotonic() - start
    assert result.exit_code == 1, result.output
    assert "Traceback" not in result.output
    assert (
        "step door check (/steps/0): no operator can answer 'Door closed?': standard input is "
        "not a terminal; run with --yes to answer yes, or with --view to answer in the browser"
    ) in result.output
    assert elapsed < 60  # not the step's 600 s timeout (the cell takes seconds to build)


def test_yes_answers_without_a_terminal(tmp_path: Path) -> None:
    task = ask_task(tmp_path)
    result = CliRunner().invoke(app, ["run", str(task), "--cell", str(tmp_path / CELL), "--yes"])
    assert result.exit_code == 0, result.output
    assert "answered yes (--yes)" in result.output
