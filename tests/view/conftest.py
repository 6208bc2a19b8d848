"""Fixtures of the viewer tests: private copies of the examples, an engine, a viewer.

Every server binds 127.0.0.1 on port 0 (the OS picks a free port).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from examples_copy import copy_examples_to

from pbd.auth import SessionSecret
from pbd.bt.engine import Engine
from pbd.cli.view import cell_viewer
from pbd.view.server import ViewerServer

REPO = Path(__file__).resolve().parents[2]
CELL = "cells/sim_panda.json"
TASK = "wafer_tray_stacking.json"


@pytest.fixture
def examples(tmp_path: Path) -> Path:
    """A private, writable copy of ``examples/`` (the frame editor writes into it)."""
    return copy_examples_to(tmp_path / "examples")


def make_viewer(
    examples: Path, engine: Engine | None = None, secret: SessionSecret | None = None
) -> ViewerServer:
    """A started viewer of the panda cell, built as the CLI builds one (``cell_viewer``)."""
    cell = examples / CELL
    source = engine.cell if engine is not None else Engine.load(examples / TASK, cell).cell
    cell_file = engine.cell_file if engine is not None else _cell_file(cell)
    task = engine.task if engine is not None else None
    viewer = cell_viewer(source, cell, cell_file, port=0, task=task, secret=secret)
    viewer.start()
    return viewer


def _cell_file(path: Path):
    from pbd.bt.engine import load_cell

    return load_cell(path)[0]


@pytest.fixture
def viewer(examples: Path) -> Iterator[ViewerServer]:
    """A viewer of the panda cell with no engine (static scene, editable frames)."""
    v = make_viewer(examples)
    yield v
    v.stop()
