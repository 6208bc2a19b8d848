"""Collision shapes in the scene's terms, as Coal geometry.

A box or a cylinder is centred on its pose (as URDF and MoveIt place them), a
cylinder's axis along the pose's z. A mesh is checked as its convex hull: Coal's
GJK on a hull is exact and fast (~22 µs for a Panda configuration), and a hull
only errs on the safe side (it covers every point of the mesh).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from pathlib import Path

import coal
import numpy as np


class MeshProblem(ValueError):
    """A mesh file that cannot serve as collision geometry (unreadable, flat, empty)."""


@dataclass(frozen=True)
class Box:
    """Full lengths along the box's own axes, m."""

    size: tuple[float, float, float]


@dataclass(frozen=True)
class Cylinder:
    """Radius and length (along z), m."""

    radius: float
    length: float


@dataclass(frozen=True)
class Mesh:
    """A mesh file (STL, OBJ, DAE) and the scale of its coordinates per axis."""

    path: Path
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)


Shape = Box | Cylinder | Mesh


def load_mesh_hull(path: Path, scale: tuple[float, float, float]) -> coal.ConvexBase:
    """The convex hull of a mesh file's vertices, scaled; :class:`MeshProblem` if unusable."""
    return _hull(str(Path(path).resolve()), tuple(float(s) for s in scale))


@cache
def _hull(path: str, scale: tuple[float, float, float]) -> coal.ConvexBase:
    try:
        mesh = coal.MeshLoader().load(path, np.array(scale))
    except Exception as exc:  # Assimp's reasons arrive as RuntimeError/ValueError text
        raise MeshProblem(_assimp_reason(str(exc))) from exc
    if mesh.num_vertices < 4:
        raise MeshProblem(f"{mesh.num_vertices} vertices, a solid needs 4 or more")
    points = np.asarray(mesh.vertices())
    extent = points.max(axis=0) - points.min(axis=0)
    if np.any(extent < 1e-4):
        raise MeshProblem(
            "it is flat (extent " + " x ".join(f"{e * 1000:.2f}" for e in extent) + " mm)"
        )
    mesh.buildConvexHull(False, "Qt")
    return mesh.convex


def _assimp_reason(text: str) -> str:
    """The loader's own line (``File is too small``) out of Coal's report around it."""
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    kept = [
        line
        for line in lines
        if not line.startswith(("From file:", "in function:", "at line:", "Hint:", "message:"))
    ]
    return kept[-1] if kept else "unreadable"


def coal_geometry(shape: Shape, inflate: float = 0.0) -> coal.CollisionGeometry:
    """The Coal geometry of a shape; ``inflate`` grows a box or a cylinder on every side."""
    if isinstance(shape, Box):
        return coal.Box(*(s + 2 * inflate for s in shape.size))
    if isinstance(shape, Cylinder):
        return coal.Cylinder(shape.radius + inflate, shape.length + 2 * inflate)
    return load_mesh_hull(shape.path, shape.scale)
