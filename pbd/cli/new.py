"""``pbd new task|objects|cell PATH``: a valid skeleton to start from, editor completion
included.

A copied example keeps its ``$schema`` path relative to where it came from, so in its
new place the editor finds no schema and completes nothing. A skeleton's ``$schema``
resolves where it is written: to the nearest ``schemas/`` folder holding the kind's
schema up to three folders above it (a checkout's own), else to the schemas written
into a ``schemas/`` folder beside the file. Each skeleton validates as written; the
next step is in its ``description``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Annotated

import typer

from pbd.cli.common import EXIT_OK, fail_usage
from pbd.cli.output import check_output, write_output

new_app = typer.Typer(
    help="Write a valid skeleton task, object library or cell file to start from.",
    no_args_is_help=True,
)
SCHEMA_DIR = "schemas"
SEARCH_UP = 3
"""Folders above the file searched for a ``schemas/`` folder (no further than a
checkout's root)."""

Path_ = Annotated[Path, typer.Argument(help="the file to write (.json)")]
Force = Annotated[bool, typer.Option("--force", help="overwrite an existing file")]


def _schema_for(path: Path, kind: str) -> str:
    """The ``$schema`` of a new ``kind`` file at ``path``: relative to it, resolving."""
    name = f"{kind}.schema.json"
    folder = path.resolve().parent
    for parent in (folder, *folder.parents)[: SEARCH_UP + 1]:
        if (parent / SCHEMA_DIR / name).is_file():
            return Path(os.path.relpath(parent / SCHEMA_DIR / name, folder)).as_posix()
        if (parent / ".git").exists():
            break  # a checkout's root: what is above it is not the project's
    from pbd.dsl.schema import render_schemas

    for file, text in render_schemas().items():
        target = folder / SCHEMA_DIR / file
        if not target.exists():
            target.parent.mkdir(exist_ok=True)
            write_output(target, text, "a schema")
    return f"{SCHEMA_DIR}/{name}"


def _include(path: Path, library: Path | None) -> list[dict]:
    if library is None:
        return []
    if not library.is_file():
        fail_usage(f"--objects {library}: no such file")
    relative = os.path.relpath(library.resolve(), path.resolve().parent)
    return [{"include": Path(relative).as_posix()}]


def _write(path: Path, kind: str, document: dict, force: bool) -> None:
    if path.suffix != ".json":
        fail_usage(f"{path}: a {kind} file is .json")
    if path.exists() and not force:
        fail_usage(f"{path} exists (--force overwrites it)")
    check_output(path, "PATH")
    doc = {"$schema": _schema_for(path, kind), **document}
    write_output(path, json.dumps(doc, indent=2) + "\n", f"the {kind} skeleton")
    typer.echo(f"next: edit it, then pbd validate {path}")
    raise typer.Exit(EXIT_OK)


@new_app.command("task")
def new_task(
    path: Path_,
    objects: Annotated[
        Path | None, typer.Option("--objects", help="object library the task includes")
    ] = None,
    force: Force = False,
) -> None:
    """A task that moves home: add its steps (docs/first-task.md)."""
    _write(path, "task", {
        "schema_version": 1,
        "kind": "task",
        "name": path.stem,
        "description": "What it does. Add steps (Perceive, Grasp, Place...): docs/first-task.md",
        "objects": _include(path, objects),
        "steps": [{"type": "Move", "name": "home", "configuration": "home"}],
    }, force)  # fmt: skip


@new_app.command("objects")
def new_objects(path: Path_, force: Force = False) -> None:
    """A library with one part type to measure and rename (docs/new-object.md)."""
    _write(path, "objects", {
        "schema_version": 1,
        "kind": "objects",
        "objects": [{
            "name": "my_part",
            "description": "Rename it; measure its box and where its tag is: docs/new-object.md",
            "dimensions": {"x": 0.05, "y": 0.05, "z": 0.03},
            "tags": [{
                "family": "tag36h11",
                "size": 0.03,
                "ids": [100],
                "pose": {"frame": "object", "position": {"x": 0.0, "y": 0.0, "z": 0.03},
                         "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
            }],
        }],
    }, force)  # fmt: skip


@new_app.command("cell")
def new_cell(
    path: Path_,
    objects: Annotated[
        Path | None, typer.Option("--objects", help="object library the cell includes")
    ] = None,
    force: Force = False,
) -> None:
    """A simulated Panda at an empty table: add the instances (docs/cells.md)."""
    mount = {"frame": "tool", "position": {"x": 0.06, "y": 0.0, "z": 0.03},
             "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}  # fmt: skip
    _write(path, "cell", {
        "schema_version": 1,
        "kind": "cell",
        "name": path.stem,
        "description": "A simulated Panda at a table. Add scene.instances: docs/cells.md",
        "backend": "sim",
        "camera": {"width": 640, "height": 480, "fx": 600.0, "fy": 600.0, "cx": 319.5,
                   "cy": 239.5, "distortion": [], "mount": mount},
        "objects": _include(path, objects),
        "scene": {"table": {"size_x": 1.2, "size_y": 1.0, "center_x": 0.45, "center_y": 0.0},
                  "instances": []},
    }, force)  # fmt: skip


def register(app: typer.Typer) -> None:
    app.add_typer(new_app, name="new")
