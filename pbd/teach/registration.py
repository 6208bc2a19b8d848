"""Registration from a 3-point annotation (the paper's kinematic registration).

The operator touches three marks with the handheld controller (or a
headset's pointer): the origin, a point on the x axis and a point in the xy
plane. They define a frame in the device's tracking frame (x towards the
second point, z normal to the plane, y completing it); the same three marks
have known positions in the cell's world (by default the table's corners:
front-left, front-right, back-left), which define the same frame in the
world. ``world_T_input = world_T_frame @ inv(input_T_frame)``.

The residual is what the three touched points miss their marks by once
registered (RMS and max, metres): it exposes a slipped touch or marks that
are not where the cell file says; the frame itself is exact by construction,
so only the residual tells the operator whether to trust it.

Saved next to the cell file in ``<cell>.registrations.json`` (see
docs/teach.md: the cell file's model has no registrations block yet).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from pbd import geometry
from pbd.cell.interfaces import Table
from pbd.dsl.cell import InputRegistration
from pbd.dsl.geometry_types import Pose, Vector3
from pbd.dsl.validate import validate_paths
from pbd.files import write_atomic
from pbd.geometry import Matrix

MIN_SPREAD_M = 0.05
"""Points closer than this, or nearly collinear, cannot define a frame."""


class RegistrationError(ValueError):
    """The points do not define a frame (too close or collinear)."""


def frame_from_points(origin, on_x, in_xy) -> Matrix:
    """The frame of a 3-point annotation: origin, +x through ``on_x``, z normal to the plane."""
    p0, p1, p2 = (np.asarray(p, dtype=float) for p in (origin, on_x, in_xy))
    x = p1 - p0
    if np.linalg.norm(x) < MIN_SPREAD_M or np.linalg.norm(p2 - p0) < MIN_SPREAD_M:
        raise RegistrationError(f"points must be at least {MIN_SPREAD_M * 1000:.0f} mm apart")
    x /= np.linalg.norm(x)
    z = np.cross(x, p2 - p0)
    if np.linalg.norm(z) < MIN_SPREAD_M * 0.2:
        raise RegistrationError("the three points are (nearly) on one line")
    z /= np.linalg.norm(z)
    y = np.cross(z, x)
    return geometry.transform(np.column_stack((x, y, z)), p0)


def table_marks(table: Table) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World positions of the default marks: the table's front-left, front-right, back-left."""
    x0, x1 = table.center_x - table.size_x / 2, table.center_x + table.size_x / 2
    y0, y1 = table.center_y - table.size_y / 2, table.center_y + table.size_y / 2
    return np.array([x0, y0, 0.0]), np.array([x1, y0, 0.0]), np.array([x0, y1, 0.0])


@dataclass(frozen=True)
class Registration:
    """world_T_input and how well the touched points fit their marks."""

    world_T_input: Matrix
    residual_rms: float
    residual_max: float
    measured: tuple[np.ndarray, ...]
    marks: tuple[np.ndarray, ...]


def register(measured, marks) -> Registration:
    """Register three touched points (device frame) onto three marks (world frame)."""
    measured = tuple(np.asarray(p, dtype=float) for p in measured)
    marks = tuple(np.asarray(p, dtype=float) for p in marks)
    if len(measured) != 3 or len(marks) != 3:
        raise RegistrationError("a registration takes exactly three points")
    world_T_input = frame_from_points(*marks) @ geometry.invert(frame_from_points(*measured))
    errors = [
        float(np.linalg.norm(world_T_input[:3, :3] @ m + world_T_input[:3, 3] - k))
        for m, k in zip(measured, marks, strict=True)
    ]
    return Registration(
        world_T_input,
        float(np.sqrt(np.mean(np.square(errors)))),
        max(errors),
        measured,
        marks,
    )


def save_registration(
    cell_path: Path, name: str, reg: Registration, *, when: datetime | None = None
) -> Path:
    """Store ``reg`` under ``registrations.NAME`` of the cell file.

    The file is rewritten through a temporary file that must validate as a cell
    file before it replaces the original: a bad write never leaves a broken cell.
    """
    data = json.loads(cell_path.read_text(encoding="utf-8"))
    stamp = (when or datetime.now(timezone.utc)).replace(microsecond=0).isoformat()
    entry = InputRegistration(
        world_T_input=Pose.from_matrix("world", reg.world_T_input),
        residual_rms_m=round(reg.residual_rms, 6),
        residual_max_m=round(reg.residual_max, 6),
        measured=[_vector(p) for p in reg.measured],
        marks=[_vector(p) for p in reg.marks],
        taught_at=stamp.replace("+00:00", "Z"),
    )
    data.setdefault("registrations", {})[name] = entry.model_dump(mode="json")

    def still_valid(tmp: Path) -> None:
        reports = validate_paths([tmp])
        if not reports[0].valid:
            problems = "; ".join(d.message for d in reports[0].diagnostics if d.severity == "error")
            raise RegistrationError(
                f"{cell_path}: the registration would make it invalid: {problems}"
            )

    write_atomic(cell_path, json.dumps(data, indent=2) + "\n", check=still_valid)
    return cell_path


def _vector(p: np.ndarray) -> Vector3:
    return Vector3(x=round(float(p[0]), 6), y=round(float(p[1]), 6), z=round(float(p[2]), 6))


def load_registration(cell_path: Path, name: str) -> Matrix | None:
    """world_T_input saved under ``registrations.NAME`` of the cell file, or None."""
    entry = json.loads(cell_path.read_text(encoding="utf-8")).get("registrations", {}).get(name)
    if entry is None:
        return None
    return InputRegistration.model_validate(entry).world_T_input.matrix()
