"""docs/first-task.md, run as written (``guide_runner``: its files written, its commands
run, its output found), in a copy of the examples and schemas."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from guide_runner import guide_actions, run_guide

ROOT = Path(__file__).resolve().parents[1]
GUIDE = ROOT / "docs" / "first-task.md"


def test_the_guide_has_files_and_commands() -> None:
    actions = guide_actions(GUIDE.read_text())
    files = [a for kind, a in actions if kind == "file"]
    commands = [a for kind, a in actions if kind == "run"]
    assert len(files) == 3 and len(commands) >= 8
    assert all(c.line.startswith("pbd ") for c in commands)
    assert any(c.exit_code == 1 for c in commands)  # the failing Perceive
    assert "docs/first-task.md" in (ROOT / "README.md").read_text()


@pytest.fixture
def workdir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    shutil.copytree(ROOT / "schemas", tmp_path / "schemas")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_every_command_of_the_guide_runs_as_written(workdir: Path) -> None:
    run_guide(GUIDE, workdir)
    assert (workdir / "report.json").is_file()
    assert (workdir / "home.png").is_file() and (workdir / "survey.png").is_file()
