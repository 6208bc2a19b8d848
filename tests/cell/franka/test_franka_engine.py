"""Tasks through the engine on the franka backend: ``pbd run`` drives franky-sim."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from franky_rig import FrankySim, franka_cell_file
from typer.testing import CliRunner

from pbd.bt.engine import Engine
from pbd.cli import app

GO_HOME = Path(__file__).resolve().parents[3] / "examples" / "tasks" / "go_home.json"


def cell_path(tmp_path: Path, host: str) -> Path:
    path = tmp_path / "franka_cell.json"
    data = franka_cell_file(host, gripper=False).model_dump(mode="json", exclude_none=True)
    path.write_text(json.dumps(data), encoding="utf-8")
    return path


def test_pbd_run_moves_the_robot_home(tmp_path):
    with FrankySim() as sim:
        result = CliRunner().invoke(
            app, ["run", str(GO_HOME), "--cell", str(cell_path(tmp_path, sim.host))]
        )
    assert result.exit_code == 0, result.output
    assert "SUCCESS:" in result.output and "2/2 step executions succeeded" in result.output


def test_a_lost_robot_fails_the_step_with_what_happened(tmp_path):
    with FrankySim() as sim:
        engine = Engine.load(GO_HOME, cell_path(tmp_path, sim.host))
        with engine:
            start = engine.cell.arm.state().q
            while np.max(np.abs(engine.cell.arm.state().q - start)) < 0.05:
                assert engine.tick() == "running"
            sim.stop()
            report = engine.run()
    assert not report.success
    assert f"the cell failed: connection to the Franka at {sim.host} lost" in report.failure
