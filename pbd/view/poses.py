"""Poses between pbd's 4x4 matrices and viser's ``(wxyz, position)`` pairs.

pbd orders quaternions ``(x, y, z, w)`` everywhere; viser (like three.js
users) takes ``w`` first. Every conversion goes through here so the order is
swapped in exactly one place.
"""

from __future__ import annotations

import numpy as np

from pbd import geometry
from pbd.geometry import Matrix

Wxyz = tuple[float, float, float, float]
Xyz = tuple[float, float, float]


def to_viser(pose: Matrix) -> tuple[Wxyz, Xyz]:
    """``(wxyz, position)`` of a 4x4 pose."""
    x, y, z, w = geometry.matrix_to_quat(pose[:3, :3])
    p = pose[:3, 3]
    return (w, x, y, z), (float(p[0]), float(p[1]), float(p[2]))


def from_viser(wxyz, position) -> Matrix:
    """The 4x4 pose of a viser ``(wxyz, position)`` pair."""
    w, x, y, z = (float(v) for v in wxyz)
    return geometry.transform(geometry.quat_to_matrix(x, y, z, w), np.asarray(position, float))
