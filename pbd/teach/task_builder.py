"""Demonstration -> task file: the perceive / grasp / place sequence as task steps.

Each Perceive of the demonstration becomes a Move to the TCP pose it was
taken from plus a Perceive of the types then known; each grasp a Grasp of
the instance held; each release over a target a Place on that instance.
Instances are named ``TYPE#TAG`` (the one carrying that tag), so the task
replays the demonstration on the same parts wherever they are perceived.
The task includes the object library by a path relative to the task file.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from pathlib import Path

from pbd.dsl.geometry_types import Pose
from pbd.teach.library import write_validated
from pbd.teach.session import DemoAction


def task_document(
    name: str, actions: Iterable[DemoAction], library: Path, task_path: Path, description: str = ""
) -> dict:
    """The task file's JSON for a demonstration (see the module doc)."""
    steps: list[dict] = []
    for k, action in enumerate(actions):
        if action.kind == "perceive":
            if action.world_T_tcp is not None:
                pose = Pose.from_matrix("world", action.world_T_tcp).model_dump(mode="json")
                steps.append({"type": "Move", "name": f"survey {k + 1}", "pose": pose})
            steps.append({"type": "Perceive", "objects": list(action.types)})
        elif action.kind == "grasp":
            steps.append({"type": "Grasp", "object": action.instance_id})
        elif action.kind == "place" and action.target_id:
            steps.append({"type": "Place", "object": action.instance_id, "on": action.target_id})
    if not steps:
        raise ValueError("the demonstration has no perceive, grasp or place to turn into steps")
    include = os.path.relpath(library.resolve(), task_path.resolve().parent)
    return {
        "schema_version": 1,
        "kind": "task",
        "name": name,
        "description": description or "Demonstrated with pbd teach.",
        "objects": [{"include": Path(include).as_posix()}],
        "steps": steps,
    }


def write_task(
    path: Path, name: str, actions: Iterable[DemoAction], library: Path, description: str = ""
) -> dict:
    """Write the demonstrated task to ``path`` (validated, atomic); returns the document."""
    doc = task_document(name, actions, library, path, description)
    write_validated(path, json.dumps(doc, indent=2) + "\n")
    return doc
