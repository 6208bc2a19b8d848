"""Small rigid-body helpers shared by every layer (the one shared type module).

Poses travel between layers as 4x4 homogeneous matrices (``numpy`` float64),
so no layer depends on another's pose class. Quaternions are always handled
in the file order ``(x, y, z, w)``, the order the task language names.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

Matrix = NDArray[np.float64]


def quat_to_matrix(x: float, y: float, z: float, w: float) -> Matrix:
    """Rotation matrix of a (normalised on the fly) quaternion."""
    n = np.sqrt(x * x + y * y + z * z + w * w)
    if n == 0.0:
        raise ValueError("zero quaternion has no rotation")
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(rotation: Matrix) -> tuple[float, float, float, float]:
    """Quaternion ``(x, y, z, w)`` with ``w >= 0`` of a rotation matrix."""
    m = np.asarray(rotation, dtype=float)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0.0:
        s = 2.0 * np.sqrt(trace + 1.0)
        w = 0.25 * s
        x = (m[2, 1] - m[1, 2]) / s
        y = (m[0, 2] - m[2, 0]) / s
        z = (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        w = (m[2, 1] - m[1, 2]) / s
        x = 0.25 * s
        y = (m[0, 1] + m[1, 0]) / s
        z = (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        w = (m[0, 2] - m[2, 0]) / s
        x = (m[0, 1] + m[1, 0]) / s
        y = 0.25 * s
        z = (m[1, 2] + m[2, 1]) / s
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        w = (m[1, 0] - m[0, 1]) / s
        x = (m[0, 2] + m[2, 0]) / s
        y = (m[1, 2] + m[2, 1]) / s
        z = 0.25 * s
    q = np.array([x, y, z, w])
    q /= np.linalg.norm(q)
    if q[3] < 0.0:
        q = -q
    return float(q[0]), float(q[1]), float(q[2]), float(q[3])


def transform(rotation: Matrix | None = None, translation=(0.0, 0.0, 0.0)) -> Matrix:
    """Homogeneous 4x4 matrix from a rotation and a translation."""
    t = np.eye(4)
    if rotation is not None:
        t[:3, :3] = rotation
    t[:3, 3] = translation
    return t


def invert(pose: Matrix) -> Matrix:
    """Inverse of a rigid transform (cheaper and exacter than ``np.linalg.inv``)."""
    inv = np.eye(4)
    r = pose[:3, :3]
    inv[:3, :3] = r.T
    inv[:3, 3] = -r.T @ pose[:3, 3]
    return inv


def axis_angle(axis, angle: float) -> Matrix:
    """Rotation matrix of ``angle`` radians about ``axis`` (Rodrigues)."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def rotation_angle(r_a: Matrix, r_b: Matrix) -> float:
    """Angle in radians of the rotation taking ``r_a`` to ``r_b``."""
    c = (float(np.vdot(np.asarray(r_a, dtype=float), np.asarray(r_b, dtype=float))) - 1.0) / 2.0
    return math.acos(min(max(c, -1.0), 1.0))  # trace(Aᵀ B) is the sum of A ∘ B


def interpolate(start: Matrix, goal: Matrix, fractions: np.ndarray) -> np.ndarray:
    """Poses (S, 4, 4) at ``fractions`` of the way: straight line, constant-axis turn."""
    fractions = np.asarray(fractions, dtype=float)
    relative = start[:3, :3].T @ goal[:3, :3]
    angle = rotation_angle(np.eye(3), relative)
    poses = np.tile(np.eye(4), (len(fractions), 1, 1))
    poses[:, :3, 3] = start[:3, 3] + fractions[:, None] * (goal[:3, 3] - start[:3, 3])
    if angle < 1e-9:
        poses[:, :3, :3] = start[:3, :3]
        return poses
    axis = _rotation_axis(relative, angle)
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    a = fractions[:, None, None] * angle
    turn = np.eye(3) + np.sin(a) * k + (1.0 - np.cos(a)) * (k @ k)
    poses[:, :3, :3] = start[:3, :3] @ turn
    return poses


def _rotation_axis(rotation: Matrix, angle: float) -> np.ndarray:
    """Unit axis of a rotation by ``angle`` (robust near pi, where the skew part vanishes)."""
    skew = np.array(
        [
            rotation[2, 1] - rotation[1, 2],
            rotation[0, 2] - rotation[2, 0],
            rotation[1, 0] - rotation[0, 1],
        ]
    )
    if angle < math.pi - 1e-3:
        return skew / (2.0 * math.sin(angle))
    sym = (rotation + np.eye(3)) / 2.0  # = axis axis^T at pi
    column = sym[:, int(np.argmax(np.diag(sym)))]
    axis = column / np.linalg.norm(column)
    return axis if axis @ skew >= 0.0 else -axis
