"""``pbd new``: skeletons that validate where they are written, their ``$schema``
resolving; and validate's warning for a ``$schema`` that does not."""

from __future__ import annotations

import json
from pathlib import Path

from examples_copy import REPO
from typer.testing import CliRunner

from pbd.cli import app

runner = CliRunner()


def run(*args) -> object:
    return runner.invoke(app, [str(a) for a in args])


def test_skeletons_validate_together_and_their_schemas_resolve(tmp_path: Path) -> None:
    parts, task, cell = (
        tmp_path / "parts.json",
        tmp_path / "task.json",
        tmp_path / "cells" / "c.json",
    )
    assert run("new", "objects", parts).exit_code == 0
    assert run("new", "task", task, "--objects", parts).exit_code == 0
    assert run("new", "cell", cell, "--objects", parts).exit_code == 0
    for path, kind in ((parts, "objects"), (task, "task"), (cell, "cell")):
        ref = json.loads(path.read_text())["$schema"]
        assert (path.parent / ref).is_file() and ref.endswith(f"{kind}.schema.json")
    assert json.loads(cell.read_text())["$schema"] == "../schemas/cell.schema.json"
    checked = run("validate", task, parts, cell, "--strict")
    assert checked.exit_code == 0, checked.output
    with_cell = run("validate", task, "--cell", cell, "--strict")
    assert with_cell.exit_code == 0, with_cell.output


def test_in_a_checkout_the_skeleton_points_at_its_schemas(tmp_path: Path) -> None:
    """Inside a tree that has a schemas/ folder, no copy is written: the path leads there."""
    (tmp_path / "schemas").mkdir()
    (tmp_path / "schemas" / "task.schema.json").write_text(
        (REPO / "schemas" / "task.schema.json").read_text()
    )
    task = tmp_path / "work" / "mine" / "t.json"
    task.parent.mkdir(parents=True)
    assert run("new", "task", task).exit_code == 0
    assert json.loads(task.read_text())["$schema"] == "../../schemas/task.schema.json"
    assert not (task.parent / "schemas").exists()


def test_an_existing_file_is_not_overwritten_and_a_bad_name_is_refused(tmp_path: Path) -> None:
    task = tmp_path / "t.json"
    task.write_text("{}")
    again = run("new", "task", task)
    assert again.exit_code == 2 and "exists (--force overwrites it)" in again.output
    assert task.read_text() == "{}"
    assert run("new", "task", task, "--force").exit_code == 0
    bad = run("new", "objects", tmp_path / "parts.yaml")
    assert bad.exit_code == 2 and ".json" in bad.output
    missing = run("new", "task", tmp_path / "u.json", "--objects", tmp_path / "none.json")
    assert missing.exit_code == 2 and "no such file" in missing.output


def test_a_copied_file_whose_schema_does_not_resolve_is_warned(tmp_path: Path) -> None:
    copy = tmp_path / "stacking.json"
    copy.write_text((REPO / "examples" / "wafer_tray_stacking.json").read_text())
    for part in ("objects/trays.json", "tasks/go_home.json"):
        (tmp_path / part).parent.mkdir(exist_ok=True)
        (tmp_path / part).write_text((REPO / "examples" / part).read_text())
    result = run("validate", copy)
    assert result.exit_code == 0
    assert "warning[schema-path]: $schema '../schemas/task.schema.json' does not resolve" in (
        result.output
    )
    assert run("validate", copy, "--strict").exit_code == 1


def test_a_missing_file_gets_a_did_you_mean_from_its_folder(tmp_path: Path) -> None:
    (tmp_path / "stacking.json").write_text("{}")
    typo = run("validate", tmp_path / "stackin.json")
    assert typo.exit_code == 2 and "(did you mean" in typo.output and "stacking.json" in typo.output
    nowhere = run("validate", tmp_path / "none" / "x.json")
    assert "there is no folder" in nowhere.output
    task = tmp_path / "t.json"
    run("new", "task", task)
    doc = json.loads(task.read_text())
    doc["steps"].append({"type": "Include", "task": "go_hom.json"})
    (tmp_path / "go_home.json").write_text("{}")
    task.write_text(json.dumps(doc))
    included = run("validate", task)
    assert "included file 'go_hom.json' does not exist (did you mean 'go_home.json'?)" in (
        included.output
    )
