"""Via-points passed without stopping, in whole runs on the sim cell (issue: cycle time).

A Grasp's post-grasp is passed on the way to the Place's pre-place, its corner rounded
within the step's ``blend`` (default 3 cm); ``"blend": 0`` asks for the stop. Where the
step after a blended motion does not move on (a Perceive, a Wait, the task's end), it
waits for the arm to arrive, so nothing looks or ends while the arm still moves.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from pbd.bt.engine import Engine
from pbd.cli import app

from .helpers import PANDA_CELL, STACKING, TENDING, edit

REST_SPEED = 0.001
"""TCP speed under which the arm is at rest, m/s."""
SAME_PLACE = 0.0001
"""Two rests nearer than this are at one place, m."""


def _recorded(task: Path, cell: Path):
    """Run ``task``; the TCP's positions and times at every control step, and the run."""
    positions, times = [], []
    engine = Engine.load(task, cell, auto_confirm=True)
    engine.cell.on_step = lambda c: (
        positions.append(c.arm.tcp_pose()[:3, 3].copy()),
        times.append(c.clock.now()),
    )
    try:
        report = engine.run()
    finally:
        engine.close()
    return np.array(times), np.array(positions), report, engine


def _stops(times: np.ndarray, positions: np.ndarray) -> int:
    """How many places the TCP came to rest at (runs of control steps under REST_SPEED;
    consecutive rests within SAME_PLACE of each other are one)."""
    speed = np.linalg.norm(np.diff(positions, axis=0), axis=1) / np.diff(times)
    resting = np.concatenate([[False], speed < REST_SPEED])
    starts = np.flatnonzero(resting & ~np.roll(resting, 1))
    places: list[np.ndarray] = []
    for i in starts:
        if not places or np.linalg.norm(positions[i] - places[-1]) > SAME_PLACE:
            places.append(positions[i])
    return len(places)


def _every_grasp(data: dict, blend: float) -> None:
    def visit(steps: list[dict]) -> None:
        for step in steps:
            if step["type"] == "Grasp":
                step["blend"] = blend
            for key in ("steps", "alternatives"):
                visit(step.get(key, []))

    visit(data["steps"])


@pytest.fixture(scope="module")
def stacking_runs(examples: Path, tmp_path_factory: pytest.TempPathFactory) -> dict:
    stopping = tmp_path_factory.mktemp("stop") / STACKING
    stopping.write_text((examples / STACKING).read_text())
    (stopping.parent / "objects").symlink_to(examples / "objects")
    (stopping.parent / "tasks").symlink_to(examples / "tasks")
    edit(stopping, lambda data: _every_grasp(data, 0.0))
    return {
        "blended": _recorded(examples / STACKING, examples / PANDA_CELL),
        "stopping": _recorded(stopping, examples / PANDA_CELL),
    }


def test_each_post_grasp_is_passed_without_stopping(stacking_runs: dict) -> None:
    times, positions, report, engine = stacking_runs["blended"]
    s_times, s_positions, s_report, _ = stacking_runs["stopping"]
    assert report.status == s_report.status == "success"
    trays = len(engine.ctx.placements)
    assert trays == 3
    assert _stops(s_times, s_positions) - _stops(times, positions) == trays  # one per tray
    assert report.sim_time_s < s_report.sim_time_s - 0.2
    assert max(p.error_m for p in engine.ctx.placements) <= 0.0002


def test_the_run_ends_with_the_arm_at_rest_after_a_blended_last_step(
    examples: Path, tmp_path: Path
) -> None:
    """A task that ends on a Grasp (its retreat may be blended) ends when the arm arrives."""
    task = tmp_path / TENDING
    task.write_text((examples / TENDING).read_text())
    (tmp_path / "objects").symlink_to(examples / "objects")
    edit(task, lambda data: data.update(steps=data["steps"][:4]))  # ... Perceive, Grasp
    times, positions, report, engine = _recorded(task, examples / PANDA_CELL)
    assert report.status == "success"
    assert engine.cell.arm.progress().arrived
    speed = np.linalg.norm(positions[-1] - positions[-2]) / (times[-1] - times[-2])
    assert speed < REST_SPEED


def test_a_blend_beyond_its_bound_is_a_located_error(examples: Path, tmp_path: Path) -> None:
    task = tmp_path / STACKING
    task.write_text((examples / STACKING).read_text())
    (tmp_path / "objects").symlink_to(examples / "objects")
    (tmp_path / "tasks").symlink_to(examples / "tasks")
    edit(task, lambda data: _every_grasp(data, 0.5))
    result = CliRunner().invoke(app, ["validate", str(task), "--format", "json"])
    assert result.exit_code != 0
    [report] = json.loads(result.stdout)["files"]
    [error] = [d for d in report["diagnostics"] if d["severity"] == "error"]
    assert error["pointer"].endswith("/blend") and "at most 0.1" in error["message"]
