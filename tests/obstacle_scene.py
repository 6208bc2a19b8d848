"""A cell with a box, a cylinder and a mesh obstacle, for the viewer and the ROS 2 bridge.

The cell file is the shipped sim Panda cell plus three obstacles away from the
table's objects (a wall turned about z, a post lying along y, a fixture mesh turned
about z); the mesh is an OBJ written here. It loads through ``load_cell`` (the
validation ``pbd run`` does), and :func:`bodies_of` gives its static bodies as the
motion scene has them (``pbd.cell.cell_file.static_bodies``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from examples_copy import copy_examples_to

from pbd.cell.cell_file import static_bodies
from pbd.dsl.cell import CellFile
from pbd.motion.scene import Body

REPO = Path(__file__).resolve().parents[1]


def _pose(x: float, y: float, z: float, axis: str, angle: float) -> dict:
    half = angle / 2
    q = {"x": 0.0, "y": 0.0, "z": 0.0, "w": math.cos(half)}
    q[axis] = math.sin(half)
    return {"frame": "world", "position": {"x": x, "y": y, "z": z}, "orientation": q}


OBSTACLES = [
    {
        "name": "wall",
        "pose": _pose(0.45, 0.75, 0.3, "z", math.radians(30)),
        "shape": {"type": "box", "size": {"x": 1.0, "y": 0.05, "z": 0.6}},
    },
    {
        "name": "post",
        "pose": _pose(0.9, -0.4, 0.05, "x", math.radians(90)),
        "shape": {"type": "cylinder", "radius": 0.04, "length": 0.3},
    },
    {
        "name": "fixture",
        "pose": _pose(-0.35, -0.45, 0.0, "z", math.radians(-45)),
        "shape": {
            "type": "mesh",
            "file": "meshes/fixture.obj",
            "scale": {"x": 0.001, "y": 0.001, "z": 0.001},
        },
    },
]
"""The obstacles the cell file gets (the mesh is drawn in mm, hence its scale)."""

FIXTURE_MM = (80.0, 60.0, 40.0)
"""The fixture mesh: a box of these lengths, mm, from its origin up (z >= 0)."""


def write_box_obj(path: Path, size: tuple[float, float, float]) -> None:
    """An OBJ box from (0, 0, 0) to ``size``: 8 vertices, 12 outward triangles."""
    sx, sy, sz = size
    corners = [(x, y, z) for x in (0, sx) for y in (0, sy) for z in (0, sz)]
    quads = [(1, 2, 4, 3), (5, 7, 8, 6), (1, 5, 6, 2), (3, 4, 8, 7), (1, 3, 7, 5), (2, 6, 8, 4)]
    lines = [f"v {x} {y} {z}" for x, y, z in corners]
    for a, b, c, d in quads:
        lines += [f"f {a} {b} {c}", f"f {a} {c} {d}"]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def obstacle_cell(root: Path) -> Path:
    """Write the cell (and its mesh) under ``root/examples/cells``; return its path."""
    examples = root / "examples"
    if not examples.exists():
        copy_examples_to(examples)
    cells = examples / "cells"
    doc = json.loads((cells / "sim_panda.json").read_text(encoding="utf-8"))
    doc["name"] = "sim_panda_obstacles"
    doc["scene"]["obstacles"] = OBSTACLES
    write_box_obj(cells / "meshes" / "fixture.obj", FIXTURE_MM)
    path = cells / "sim_panda_obstacles.json"
    path.write_text(json.dumps(doc, indent=2), encoding="utf-8")
    return path


def bodies_of(cell: CellFile, base: Path) -> list[Body]:
    """The cell file's obstacles as the motion scene's bodies (mesh files from ``base``)."""
    return [b for b in static_bodies(cell, base) if b.kind == "obstacle"]
