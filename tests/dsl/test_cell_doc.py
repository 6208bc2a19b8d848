"""``docs/cells.md`` agrees with the cell-file models (field names, required, defaults)."""

from __future__ import annotations

import json

import pytest
from pydantic import BaseModel, TypeAdapter

from pbd.dsl import cell

from .helpers import REPO
from .test_doc import _sections, _table, _unquote

DOC = REPO / "docs" / "cells.md"
MODELS: dict[str, type[BaseModel]] = {
    m.__name__: m
    for m in (
        cell.CellFile, cell.RobotSpec, cell.CameraSpec, cell.GripperSpec, cell.DeviceSpec,
        cell.SceneSpec, cell.TableSpec, cell.InstanceSpec, cell.SimSpec, cell.SafetySpec,
        cell.InputRegistration, cell.FrankaSpec, cell.FrankaMargins, cell.LoadSpec,
        cell.CollisionSpec,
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
