"""Demonstration -> task file: the looks, grasps and places as task steps that run.

Each perceive the operator pressed becomes a Move to the TCP pose it was pressed at
and a Perceive of the instances in view there (the held one left out: pressed
mid-carry, it is a look at the target below); each grasp a Grasp of the instance
held; each release over a target a Place on that instance. Instances are named
``TYPE#TAG`` (the one carrying that tag), so the task replays the demonstration on
the same parts wherever they are perceived.

A run knows only what its own steps perceived, while the session also saw the scene
through its 5 Hz looks. So every instance a Grasp or Place needs that no earlier look
perceived is looked for at the start of the task, from where the session first saw it
(with the hand empty, if it ever was): a demonstration given without a survey still
yields a task that runs. The task includes the object library by a path relative to
the task file.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pbd.dsl.geometry_types import Pose
from pbd.geometry import Matrix, rotation_angle
from pbd.teach.library import write_validated
from pbd.teach.session import DemoAction

SAME_POSE_M, SAME_POSE_RAD = 0.001, 0.01
"""Sightings this close are one look."""


@dataclass(frozen=True)
class DemonstratedTask:
    """The task's JSON and what the builder added to make it run."""

    document: dict
    added: tuple[str, ...]
    """One line per look added (which instances, why)."""


def demonstrated_task(
    name: str,
    actions: Iterable[DemoAction],
    library: Path,
    task_path: Path,
    sightings: Mapping[str, Matrix] | None = None,
    description: str = "",
) -> DemonstratedTask:
    """The task file's JSON for a demonstration (see the module doc). Raises ValueError
    when there is no step, or a Grasp or Place needs an instance the session never saw."""
    sightings = sightings or {}
    steps: list[dict] = []
    perceived: set[str] = set()
    missing: list[str] = []  # instances to look for first, in the order they are needed
    looks = 0

    def need(instance: str, step: str) -> None:
        if instance in perceived or instance in missing:
            return
        if instance not in sightings:
            raise ValueError(
                f"{step} needs {instance}, which the camera never saw: perceive it first"
            )
        missing.append(instance)

    for action in actions:
        if action.kind == "perceive" and action.seen:
            looks += 1
            if action.world_T_tcp is not None:
                steps.append(_move(f"look {looks}", action.world_T_tcp))
            steps.append({"type": "Perceive", "name": f"perceive {looks}",
                          "objects": list(action.seen)})  # fmt: skip
            perceived.update(action.seen)
        elif action.kind == "grasp":
            need(action.instance_id, f"the grasp of {action.instance_id}")
            steps.append({"type": "Grasp", "object": action.instance_id})
        elif action.kind == "place" and action.target_id:
            need(action.target_id, f"the place of {action.instance_id}")
            steps.append({"type": "Place", "object": action.instance_id, "on": action.target_id})
    if not steps:
        raise ValueError("the demonstration has no perceive, grasp or place to turn into steps")
    first, added = _first_looks(missing, sightings)
    include = os.path.relpath(library.resolve(), task_path.resolve().parent)
    document = {
        "schema_version": 1,
        "kind": "task",
        "name": name,
        "description": description or "Demonstrated with pbd teach.",
        "objects": [{"include": Path(include).as_posix()}],
        "steps": first + steps,
    }
    return DemonstratedTask(document, tuple(added))


def _move(name: str, world_T_tcp: Matrix) -> dict:
    pose = Pose.from_matrix("world", world_T_tcp).model_dump(mode="json")
    return {"type": "Move", "name": name, "pose": pose}


def _first_looks(
    instances: list[str], sightings: Mapping[str, Matrix]
) -> tuple[list[dict], list[str]]:
    """A Move and a Perceive per sighting pose, for instances no look of the
    demonstration perceived before they were needed."""
    groups: list[tuple[Matrix, list[str]]] = []
    for instance in instances:
        pose = sightings[instance]
        for seen_from, members in groups:
            if (
                np.linalg.norm(seen_from[:3, 3] - pose[:3, 3]) <= SAME_POSE_M
                and rotation_angle(seen_from[:3, :3], pose[:3, :3]) <= SAME_POSE_RAD
            ):
                members.append(instance)
                break
        else:
            groups.append((pose, [instance]))
    steps, added = [], []
    for k, (pose, members) in enumerate(groups, start=1):
        steps.append(_move(f"first look {k}", pose))
        steps.append({"type": "Perceive", "name": f"find {', '.join(members)}",
                      "objects": members})  # fmt: skip
        added.append(
            f"first look {k}: {', '.join(members)} (no look of the demonstration perceived "
            "it before it was needed; looked for where the session first saw it)"
        )
    return steps, added


def write_task(
    path: Path,
    name: str,
    actions: Iterable[DemoAction],
    library: Path,
    sightings: Mapping[str, Matrix] | None = None,
    description: str = "",
) -> DemonstratedTask:
    """Write the demonstrated task to ``path`` (validated, atomic)."""
    task = demonstrated_task(name, actions, library, path, sightings, description)
    write_validated(path, json.dumps(task.document, indent=2) + "\n")
    return task
