"""``docs/cells.md`` agrees with the cell-file models (field names, required, defaults,
ranges) and with the codes of the robot checks."""

from __future__ import annotations

import json
import re

import annotated_types as at
import pytest
from pydantic import BaseModel, TypeAdapter

from pbd.dsl import cell, gripper_geometry

from .helpers import REPO
from .test_doc import _sections, _table, _unquote

DOC = REPO / "docs" / "cells.md"
MODELS: dict[str, type[BaseModel]] = {
    m.__name__: m
    for m in (
        cell.CellFile, cell.RobotSpec, cell.CameraSpec, cell.GripperSpec, cell.DeviceSpec,
        cell.SceneSpec, cell.TableSpec, cell.InstanceSpec, cell.SimSpec, cell.SafetySpec,
        cell.ObstacleSpec, cell.BoxShape, cell.ObstacleSize, cell.CylinderShape, cell.MeshShape,
        cell.MeshScale,
        cell.InputRegistration, cell.FrankaSpec, cell.FrankaMargins, cell.LoadSpec,
        cell.CollisionSpec, cell.MountCalibration, cell.CalibrationBoard,
        cell.Ros2Spec, cell.Ros2GripperSpec, cell.Ros2CameraSpec,
        gripper_geometry.GripperGeometrySpec, gripper_geometry.BoxSize,
    )
}  # fmt: skip


@pytest.mark.parametrize("name", sorted(MODELS))
def test_cell_field_table_matches_the_model(name: str) -> None:
    sections = _sections(DOC.read_text(encoding="utf-8"))
    assert name in sections, f"docs/cells.md has no section for {name}"
    documented = {_unquote(r["field"]): r["default"] for r in _table(sections[name])}
    fields = {(f.alias or n): f for n, f in MODELS[name].model_fields.items()}
    assert sorted(documented) == sorted(fields), f"{name}: fields differ"
    for key, field in fields.items():
        if field.is_required():
            assert documented[key] == "required", f"{name}.{key} is required"
            continue
        written = TypeAdapter(field.annotation).validate_python(
            json.loads(_unquote(documented[key]))
        )
        assert written == field.get_default(call_default_factory=True), f"{name}.{key}"


def _interval(field) -> str | None:
    """A field's numeric range as the doc writes it: ``[64, 8192]``, ``(0, 1]``, ``>= 0``."""
    bounds = {type(m): m for m in field.metadata if isinstance(m, (at.Ge, at.Gt, at.Le, at.Lt))}
    if not bounds:
        return None

    def text(value: float) -> str:
        return str(value) if isinstance(value, int) else f"{value:g}"

    low = bounds.get(at.Ge) or bounds.get(at.Gt)
    high = bounds.get(at.Le) or bounds.get(at.Lt)
    lo = (
        None
        if low is None
        else ("[" if isinstance(low, at.Ge) else "(")
        + text(low.ge if isinstance(low, at.Ge) else low.gt)
    )
    hi = (
        None
        if high is None
        else text(high.le if isinstance(high, at.Le) else high.lt)
        + ("]" if isinstance(high, at.Le) else ")")
    )
    if lo and hi:
        return f"{lo}, {hi}"
    return f">= {lo[1:]}" if lo else f"<= {hi[:-1]}"


@pytest.mark.parametrize("name", sorted(MODELS))
def test_the_documented_ranges_are_the_models(name: str) -> None:
    rows = _table(_sections(DOC.read_text(encoding="utf-8"))[name])
    fields = {(f.alias or n): f for n, f in MODELS[name].model_fields.items()}
    bounded = {key: _interval(f) for key, f in fields.items() if _interval(f) is not None}
    if not bounded:
        return
    documented = {_unquote(r["field"]): r["range"] for r in rows}
    for key, interval in bounded.items():
        assert documented[key] == f"`{interval}`", f"{name}.{key}"


def test_the_robot_check_codes_are_documented() -> None:
    source = (REPO / "pbd" / "bt" / "cell_checks.py").read_text(encoding="utf-8")
    emitted = set(re.findall(r'"error",\s*"([a-z][a-z0-9-]*)"', source))
    section = DOC.read_text(encoding="utf-8").split("## Ranges and checks", 1)[1]
    documented = {_unquote(r["code"]) for r in _table(section.split("\n## ", 1)[0])}
    assert documented == emitted
