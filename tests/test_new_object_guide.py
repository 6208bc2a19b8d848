"""docs/new-object.md, run as written (``guide_runner``) in an empty scratch folder: a
part defined by hand, found by the camera, checked with the cell, picked and put down."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from guide_runner import guide_actions, run_guide

ROOT = Path(__file__).resolve().parents[1]
GUIDE = ROOT / "docs" / "new-object.md"


def test_the_guide_defines_a_part_and_runs_a_task_with_it() -> None:
    actions = guide_actions(GUIDE.read_text())
    files = [a[0] for kind, a in actions if kind == "file"]
    commands = [a.line for kind, a in actions if kind == "run"]
    assert files == ["my_parts.json", "my_cell.json", "move_the_cup.json"]
    assert commands[0].startswith("pbd new objects") and "pbd run" in commands[-1]
    assert "docs/new-object.md" in (ROOT / "README.md").read_text()


def test_every_command_of_the_guide_runs_as_written(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    run_guide(GUIDE, tmp_path)
    assert (tmp_path / "schemas" / "objects.schema.json").is_file()  # written by pbd new
    cup = json.loads((tmp_path / "my_parts.json").read_text())["objects"][0]
    assert cup["name"] == "cup"
