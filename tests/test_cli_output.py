"""Files the CLI writes: checked before the work, written whole with the umask's mode, named.

The two cases of the issue: ``pbd run ... --json /proc/r.json`` and ``pbd compile --dot
DIR`` exit 2 before anything runs and leave no file behind.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest
from typer.testing import CliRunner

from pbd.cli import app
from pbd.cli import output as output_module
from pbd.cli.output import OutputError, write_atomic

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
TASK = EXAMPLES / "machine_tending.json"
CELL = EXAMPLES / "cells" / "sim_panda.json"
runner = CliRunner()


def _invoke(*args: str | Path):
    result = runner.invoke(app, [str(a) for a in args])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    return result


def test_run_report_into_proc_is_a_usage_error_before_the_run() -> None:
    result = _invoke("run", TASK, "--cell", CELL, "--json", "/proc/r.json")
    assert result.exit_code == 2
    assert result.stderr.startswith("error: --json /proc/r.json: cannot create files in /proc")
    assert result.stdout == ""  # no step started, no summary
    assert not Path("/proc/r.json").exists()


def test_run_report_onto_a_directory_is_a_usage_error(tmp_path: Path) -> None:
    result = _invoke("run", TASK, "--cell", CELL, "--json", tmp_path)
    assert result.exit_code == 2
    assert f"--json {tmp_path}: is a directory" in result.stderr
    assert result.stdout == "" and list(tmp_path.iterdir()) == []


def test_compile_dot_onto_a_directory_leaves_nothing_behind(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    result = _invoke("compile", TASK, "--dot", out)
    assert result.exit_code == 2
    assert f"--dot {out}: is a directory" in result.stderr
    assert list(tmp_path.rglob("*")) == [out]  # no stray .out.* temp file


def test_a_folder_below_a_file_is_a_usage_error(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    result = _invoke("compile", TASK, "--dot", blocker / "tree.dot")
    assert result.exit_code == 2 and "is not a folder" in result.stderr
    assert blocker.read_text() == ""


@pytest.mark.parametrize("umask", [0o027, 0o002])
def test_the_graph_is_named_after_the_task_and_written_with_the_umask(
    tmp_path: Path, umask: int
) -> None:
    dot = tmp_path / "graphs" / "tree.dot"  # missing folders are made
    old = os.umask(umask)
    try:
        result = _invoke("compile", TASK, "--dot", dot)
    finally:
        os.umask(old)
    assert result.exit_code == 0, result.output
    assert result.stderr == f"wrote the Graphviz graph: {dot}\n"
    text = dot.read_text()
    assert text.startswith("digraph machine_tending {")
    assert "pastafarianism" not in text
    assert stat.S_IMODE(dot.stat().st_mode) == 0o666 & ~umask
    assert sorted(p.name for p in dot.parent.iterdir()) == ["tree.dot"]


def test_a_failed_write_removes_its_temporary_file(tmp_path: Path, monkeypatch) -> None:
    target = tmp_path / "report.json"
    target.write_text("old")

    def refuse(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(output_module.os, "replace", refuse)
    with pytest.raises(OutputError, match="No space left on device"):
        write_atomic(target, "new")
    assert [p.name for p in tmp_path.iterdir()] == ["report.json"]
    assert target.read_text() == "old"


def test_perceive_image_onto_a_directory_exits_2_before_looking(tmp_path: Path) -> None:
    result = _invoke("perceive", "--cell", CELL, "--image", tmp_path)
    assert result.exit_code == 2
    assert f"--image {tmp_path}: is a directory" in result.stderr
    not_image = _invoke("perceive", "--cell", CELL, "--image", tmp_path / "seen.txt")
    assert not_image.exit_code == 2 and "image suffix" in not_image.stderr
    assert list(tmp_path.iterdir()) == []
