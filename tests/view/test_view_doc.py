"""docs/viewer.md matches the code: the CLI's options and the scene's node names
(those of a run on the panda cell, and the obstacles of the sorting cell with a wall)."""

from __future__ import annotations

import json
import re
from pathlib import Path

from typer.testing import CliRunner

from pbd.bt.engine import Engine, load_cell
from pbd.cell.registry import open_cell
from pbd.cli import app
from pbd.cli.view import start_viewer

from .conftest import CELL, REPO, TASK, make_viewer

DOC = (REPO / "docs" / "viewer.md").read_text(encoding="utf-8")


def test_documented_options_are_the_commands_options() -> None:
    documented = set(re.findall(r"^\| `(--[a-z-]+)", DOC, flags=re.MULTILINE))
    result = CliRunner().invoke(app, ["view", "--help"], env={"COLUMNS": "200"})
    actual = set(re.findall(r"(--[a-z][a-z-]+)", result.output)) - {"--help"}
    assert documented == actual


def test_documented_nodes_exist(examples: Path) -> None:
    cell = json.loads((examples / CELL).read_text())
    cell["camera"]["depth"] = True  # for /depth/points
    (examples / CELL).write_text(json.dumps(cell))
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
    names += obstacle_nodes(examples / "cells" / "sim_sorting_wall.json")
    rows = re.findall(r"^\| `(/[^`]+)`", DOC, flags=re.MULTILINE)
    assert len(rows) >= 10
    for row in rows:
        prefix = row.split("<")[0].split("{")[0].rstrip("/")
        assert any(n == prefix or n.startswith(prefix + "/") for n in names), row


def obstacle_nodes(cell: Path) -> list[str]:
    """The nodes of ``pbd view --cell CELL``'s viewer (the panda cell has no obstacles)."""
    cell_file, objects, _ = load_cell(cell)
    sim = open_cell(cell_file, objects, cell.parent)
    try:
        viewer = start_viewer(sim, cell, cell_file, "127.0.0.1", 0)
        try:
            return viewer.node_names()
        finally:
            viewer.stop()
    finally:
        sim.close()
