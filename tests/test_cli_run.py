"""``pbd run``: exit codes, the live view and summary, the JSON report.

Most cases run the typer app in-process (CliRunner); one runs the installed
console script, to prove that no traceback reaches a user for bad input.
"""

from __future__ import annotations

import json
import os
import re
import stat
import subprocess
import sys
from pathlib import Path

import pytest
from examples_copy import copy_examples_to
from typer.testing import CliRunner

from pbd.cli import app

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
TENDING = "machine_tending.json"
CELL = "cells/sim_panda.json"


@pytest.fixture(scope="module")
def examples(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("cli_run") / "examples"
    copy_examples_to(root)
    return root


def _edit(path: Path, change) -> Path:
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data, indent=2))
    return path


def _run(*args: str | Path):
    result = CliRunner().invoke(app, ["run", *(str(a) for a in args)])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    return result


@pytest.fixture(scope="module")
def success(examples: Path, tmp_path_factory: pytest.TempPathFactory):
    report = tmp_path_factory.mktemp("reports") / "nested" / "tending.json"
    return _run(examples / TENDING, "--cell", examples / CELL, "--json", report), report


def test_success_exits_0_with_a_summary(success) -> None:
    result, _ = success
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert any(line.startswith("SUCCESS: ") and "on sim_panda" in line for line in lines)
    assert any("10/10 step executions succeeded" in line for line in lines)
    assert any("2 placement(s), worst error" in line for line in lines)
    # the live view: one line per finished step, the cell's clock with its unit first,
    # then the step's name (or kind and object) and its pointer after it
    done = [line for line in lines if " ok   " in line]
    assert len(done) == 10
    assert all(re.match(r"\[sim +\d+\.\d\d s\] ok   .+ \(/steps/[0-9/a-z]+\)$", d) for d in done)
    assert any(d.endswith(" ok   load the fixture (/steps/4)") for d in done), done
    assert any(d.endswith(" ok   Move home (/steps/0)") for d in done), done


def test_the_report_is_named_on_stderr_with_the_umask_mode(success) -> None:
    result, report = success
    assert f"wrote the run report: {report}" in result.stderr
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(report.stat().st_mode) == 0o666 & ~mask


def test_json_report_is_written(success) -> None:
    _, path = success
    data = json.loads(path.read_text())
    assert data["success"] is True
    assert data["status"] == "success"
    assert data["sim_time_s"] > 0 and data["wall_time_s"] > 0
    assert [s["pointer"] for s in data["steps"]][:3] == ["/steps/0", "/steps/1", "/steps/2"]
    for step in data["steps"]:
        assert {"pointer", "primitive", "status", "duration_s"} <= set(step)
    assert [p["object"] for p in data["placements"]] == ["wafer_tray#1"] * 2
    assert all(p["error_m"] <= 0.001 for p in data["placements"])
    assert not list(path.parent.glob(".*"))  # no temporary file left behind


def test_failed_task_exits_1_and_names_the_step(examples: Path, tmp_path: Path) -> None:
    cell = examples / "cells" / "no_fixture.json"
    cell.write_text((examples / CELL).read_text())
    _edit(
        cell,
        lambda d: d["scene"].update(
            instances=[i for i in d["scene"]["instances"] if i["type"] != "inspection_fixture"]
        ),
    )
    report = tmp_path / "failed.json"
    result = _run(examples / TENDING, "--cell", cell, "--json", report)
    assert result.exit_code == 1, result.output
    assert "FAILURE: " in result.stdout
    assert "step Perceive wafer_tray#1, inspection_fixture (/steps/2): not found" in result.stdout
    assert "inspection_fixture" in result.stdout.splitlines()[-1]
    data = json.loads(report.read_text())
    assert data["success"] is False
    assert data["failure"].startswith("step Perceive wafer_tray#1, inspection_fixture (/steps/2)")
    assert [s["status"] for s in data["steps"]] == ["success", "success", "failure"]


def test_invalid_task_exits_1_with_a_located_message(examples: Path) -> None:
    task = examples / "broken.json"
    task.write_text((examples / TENDING).read_text())
    _edit(task, lambda d: d["steps"][1].update(to="nowhere"))
    result = _run(task, "--cell", examples / CELL)
    assert result.exit_code == 1
    assert "broken.json:" in result.output
    assert "/steps/1/to" in result.output
    assert "nowhere" in result.output
    assert "Traceback" not in result.output


def test_invalid_cell_exits_1_with_a_located_message(examples: Path) -> None:
    cell = examples / "cells" / "bad_gripper.json"
    cell.write_text((examples / CELL).read_text())
    _edit(cell, lambda d: d["gripper"].update(max_force=-1.0))
    result = _run(examples / TENDING, "--cell", cell)
    assert result.exit_code == 1
    assert "bad_gripper.json:" in result.output
    assert "/gripper/max_force" in result.output


@pytest.mark.parametrize("which", ["task", "cell"])
def test_missing_file_exits_2(examples: Path, tmp_path: Path, which: str) -> None:
    task, cell = examples / TENDING, examples / CELL
    if which == "task":
        task = tmp_path / "absent.json"
    else:
        cell = tmp_path / "absent.json"
    result = _run(task, "--cell", cell)
    assert result.exit_code == 2
    assert "absent.json: no such file" in result.output


def test_cell_whose_robot_urdf_is_missing_is_a_located_error(examples: Path) -> None:
    """The cell checks find it before the cell is built (it used to be exit 2, unlocated)."""
    cell = examples / "cells" / "no_urdf.json"
    cell.write_text((examples / CELL).read_text())
    _edit(cell, lambda d: d["robot"].update(model="robots/absent.urdf", tcp_frame="tcp"))
    result = _run(examples / TENDING, "--cell", cell)
    assert result.exit_code == 1
    assert result.output.startswith(f"{cell}:")
    assert "error[robot-model]: robot model 'robots/absent.urdf'" in result.output
    assert result.output.rstrip().endswith("(at /robot/model)")
    assert "Traceback" not in result.output


def test_missing_cell_option_is_a_usage_error(examples: Path) -> None:
    assert _run(examples / TENDING).exit_code == 2


def test_console_script_shows_no_traceback(examples: Path) -> None:
    task = examples / "not_json.json"
    task.write_text('{"schema_version": 1, "kind": "task", "name": ')
    script = Path(sys.executable).with_name("pbd")
    fallback = [sys.executable, "-c", "import pbd.cli; pbd.cli.main()"]
    command = [str(script)] if script.exists() else fallback
    proc = subprocess.run(
        [*command, "run", str(task), "--cell", str(examples / CELL)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout
    assert "not_json.json:1:" in proc.stderr
