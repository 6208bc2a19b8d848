"""Where an object seen standing can be resting: the table, or the top of a known object.

A single tag measures its distance worst (a 40 mm tag at 0.7 m: ±1-2 mm, and its
tilt, through the lever arm from the tag to the object's centre, adds as much), but
an object standing in a cell rests on something whose height is known: the table
top, or the top face of an object the scene already holds under it. Measured on the
wafer task at ``shop-floor`` (seed 12): the stack plate seen 2.8 mm low from the
survey, so the tray was placed 2.8 mm into it. The perceiver holds a standing
object's base to the nearest such surface within :data:`REST_GATE_M` of where the
pixels put it, and leaves it free where none is that near (held in the air, or on
something not yet seen).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from pbd.geometry import Matrix, invert

REST_GATE_M = 0.006
"""Farthest a base seen can lie from a surface and still be taken to rest on it, m: above
the depth error of a tag at 1 m on a calibrated camera (≤ 3 mm), below half the
thinnest support of the examples (a 5 mm bin, whose top is then the nearer one)."""


def resting_height(
    world_T_object: Matrix,
    instance_id: str,
    surface_z: float,
    priors: Mapping[str, Matrix],
    sizes: Mapping[str, tuple[float, float, float]],
    up: np.ndarray,
    gate: float = REST_GATE_M,
) -> float | None:
    """The height (along ``up``) of the surface the object's base rests on, or None.

    Candidates are ``surface_z`` (the table) and the top of every other instance in
    ``priors`` whose footprint (``sizes``) lies under the base's centre."""
    base = world_T_object[:3, 3]
    level = float(up @ base)
    heights = [surface_z]
    for other, pose in priors.items():
        size = sizes.get(other)
        if other == instance_id or size is None:
            continue
        local = invert(np.asarray(pose, dtype=float)) @ np.append(base, 1.0)
        if abs(local[0]) <= size[0] / 2 and abs(local[1]) <= size[1] / 2:
            heights.append(float(up @ (pose[:3, 3] + size[2] * pose[:3, 2])))
    nearest = min(heights, key=lambda h: abs(h - level))
    return nearest if abs(nearest - level) <= gate else None
