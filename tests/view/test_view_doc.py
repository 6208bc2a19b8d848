"""docs/viewer.md matches the code: the CLI's options and the scene's node names."""

from __future__ import annotations

import re
from pathlib import Path

from typer.testing import CliRunner

from pbd.bt.engine import Engine
from pbd.cli import app

from .conftest import CELL, REPO, TASK, make_viewer

DOC = (REPO / "docs" / "viewer.md").read_text(encoding="utf-8")


def test_documented_options_are_the_commands_options() -> None:
    documented = set(re.findall(r"^\| `(--[a-z-]+)", DOC, flags=re.MULTILINE))
    result = CliRunner().invoke(app, ["view", "--help"], env={"COLUMNS": "200"})
    actual = set(re.findall(r"(--[a-z][a-z-]+)", result.output)) - {"--help"}
    assert documented == actual


def test_documented_nodes_exist(examples: Path) -> None:
    engine = Engine.load(examples / TASK, examples / CELL)
    viewer = make_viewer(examples, engine)
    try:
        viewer.attach_engine(engine)
        while len(engine.memory.instances()) < 5 and engine.cell.clock.now() < 30.0:
            engine.tick()
        viewer.update()
        viewer.editor.select("wafer_tray · grasp · pre_grasp")  # brings up /editor
        names = viewer.node_names()
    finally:
        viewer.stop()
    rows = re.findall(r"^\| `(/[^`]+)`", DOC, flags=re.MULTILINE)
    assert len(rows) >= 10
    for row in rows:
        prefix = row.split("<")[0].split("{")[0].rstrip("/")
        assert any(n == prefix or n.startswith(prefix + "/") for n in names), row
