"""Builders for the engine tests: private copies of the examples, edited cells, recorded runs.

The tests derive every odd cell (an object missing, moved, out of reach, a weak
gripper) from the shipped examples instead of committing fixture files, so a
change to the examples is exercised here at once.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from examples_copy import copy_examples_to

from pbd.bt.context import Event
from pbd.bt.engine import Engine, RunReport

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = REPO / "examples"

STACKING = "wafer_tray_stacking.json"
TENDING = "machine_tending.json"
SORTING = "sort_parts.json"
PANDA_CELL = "cells/sim_panda.json"
SORTING_CELL = "cells/sim_sorting.json"

PLACEMENT_BAR_M = 0.001
"""The paper's millimetre accuracy: every placement must be at least this good."""


def copy_examples(dest: Path) -> Path:
    """A private, writable copy of ``examples/`` (with its includes) under ``dest``."""
    root = dest / "examples"
    copy_examples_to(root)
    return root


def edit(path: Path, change: Callable[[Any], object]) -> Path:
    """Apply ``change`` to the parsed JSON of ``path`` (in place) and write it back."""
    data = json.loads(path.read_text(encoding="utf-8"))
    change(data)
    path.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    return path


def instance(cell: dict, type_name: str, tag_id: int) -> dict:
    """The scene entry of ``TYPE#TAG`` in a parsed cell file."""
    for entry in cell["scene"]["instances"]:
        if entry["type"] == type_name and entry["tag_id"] == tag_id:
            return entry
    raise KeyError(f"{type_name}#{tag_id}")


def put(cell: dict, type_name: str, tag_id: int, x: float, y: float, yaw: float) -> None:
    """Move an instance on the table to ``(x, y)`` turned by ``yaw`` about world z."""
    pose = instance(cell, type_name, tag_id)["pose"]
    pose["position"] = {"x": x, "y": y, "z": 0.0}
    pose["orientation"] = {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}


def object_type(library: dict, name: str) -> dict:
    """The entry of object type ``name`` in a parsed object library."""
    return next(o for o in library["objects"] if o["name"] == name)


@dataclass
class Run:
    """An engine after a run, with every event it emitted, in order."""

    engine: Engine
    report: RunReport
    events: list[Event] = field(default_factory=list)

    def kinds(self, *wanted: str) -> list[Event]:
        return [e for e in self.events if e.kind in wanted]

    def failures(self) -> list[Event]:
        return self.kinds("step_failed")


def start(task: Path, cell: Path, **kwargs: Any) -> tuple[Engine, list[Event]]:
    """A loaded engine whose events are being recorded (the caller closes it)."""
    engine = Engine.load(task, cell, **kwargs)
    events: list[Event] = []
    engine.subscribe(events.append)
    return engine, events


def run(task: Path, cell: Path, **kwargs: Any) -> Run:
    """Load and run a task to its end (blocking) on a sim cell, then close its devices.

    The closed engine still answers for its report, records and simulated world.
    """
    engine, events = start(task, cell, **kwargs)
    try:
        report = engine.run()
    finally:
        engine.close()
    return Run(engine, report, events)
