"""``pbd view``: serves until Ctrl-C, and bad input gets one line and an exit code."""

from __future__ import annotations

import json
import os
import subprocess
import urllib.request
from pathlib import Path

import pytest
from interruptible import PBD, interrupt, reaped
from typer.testing import CliRunner

from pbd.cli import app

from .conftest import CELL, REPO, TASK
from .wire import Nodes, WireClient

runner = CliRunner()


def test_missing_cell_is_a_usage_error(tmp_path: Path) -> None:
    result = runner.invoke(app, ["view", "--cell", str(tmp_path / "nope.json")])
    assert result.exit_code == 2
    assert "no such file" in result.output


def test_invalid_cell_exits_1_with_located_errors(examples: Path) -> None:
    cell = examples / CELL
    data = json.loads(cell.read_text())
    data["scene"]["instances"][0]["type"] = "no_such_type"
    cell.write_text(json.dumps(data, indent=2))
    result = runner.invoke(app, ["view", "--cell", str(cell)])
    assert result.exit_code == 1
    assert "unknown-object" in result.output
    assert "Traceback" not in result.output


def test_bad_port_is_a_usage_error(examples: Path) -> None:
    result = runner.invoke(app, ["view", "--cell", str(examples / CELL), "--port", "70000"])
    assert result.exit_code == 2
    assert "--port" in result.output


def test_serves_the_cell_until_interrupted(examples: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    cmd = [
        *PBD, "view",
        "--cell", str(examples / CELL), "--task", str(examples / TASK), "--port", "0",
    ]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env)  # fmt: skip
    with reaped(proc):
        line = proc.stdout.readline()
        assert line.startswith("viewer: http://127.0.0.1:"), line
        url = line.split()[1]
        with urllib.request.urlopen(url, timeout=10) as response:
            assert response.status == 200
        _, err = interrupt(proc, 30)
    assert proc.returncode == 0, err
    assert "warning" not in err  # loopback: no exposure warning


def test_a_browser_is_shown_the_cells_obstacles(examples: Path) -> None:
    """``pbd view`` on the sorting cell with a wall: the page receives ``/obstacles/wall``,
    a box of the cell file's size at the cell file's pose (read as the browser reads it)."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    cmd = [*PBD, "view", "--cell", str(examples / "cells" / "sim_sorting_wall.json"),
           "--port", "0"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env)  # fmt: skip
    with reaped(proc):
        line = proc.stdout.readline()
        assert line.startswith("viewer: http://127.0.0.1:"), line
        port = int(line.split()[1].rstrip("/").rsplit(":", 1)[1])
        client = WireClient(port)
        try:

            def wall_placed(nodes: Nodes) -> bool:
                kinds = {m["type"] for m in nodes.get("/obstacles/wall", [])}
                return {"BoxMessage", "SetPositionMessage"} <= kinds

            nodes = client.read_scene(wall_placed, timeout=30.0)
        finally:
            client.close()
        _, err = interrupt(proc, 30)
    assert proc.returncode == 0, err
    wall = {m["type"]: m for m in nodes.get("/obstacles/wall", [])}
    assert set(wall) >= {"BoxMessage", "SetPositionMessage"}, sorted(nodes)
    assert wall["BoxMessage"]["props"]["dimensions"] == pytest.approx([0.4, 0.02, 0.2])
    assert wall["SetPositionMessage"]["position"] == pytest.approx([0.45, 0.2, 0.1])
    assert "/obstacles/wall/label" in nodes
    assert "/table" in nodes


def test_exposure_warning_only_off_loopback() -> None:
    from pbd.cli.view import exposure_warning

    assert exposure_warning("127.0.0.1") is None
    assert exposure_warning("localhost") is None
    message = exposure_warning("0.0.0.0")
    assert message is not None and message.startswith("warning: binding 0.0.0.0")


def test_exposed_host_warns_and_an_unbindable_one_is_a_usage_error(examples: Path) -> None:
    # 192.0.2.1 (TEST-NET-1) is no address of this machine: the bind fails locally,
    # nothing is served and no packet leaves.
    result = runner.invoke(app, ["view", "--cell", str(examples / CELL), "--host", "192.0.2.1"])
    assert result.exit_code == 2
    assert "warning: binding 192.0.2.1" in result.output
    assert "cannot serve on 192.0.2.1" in result.output
