"""The committed JSON Schemas: no drift from the models, and the examples obey them."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from jsonschema import Draft202012Validator

from pbd.dsl import validate_paths
from pbd.dsl.schema import DRAFT, render_schemas

ROOT = Path(__file__).resolve().parents[1]
SCHEMAS = ROOT / "schemas"
EXAMPLE_FILES = sorted((ROOT / "examples").rglob("*.json"))


def test_committed_schemas_equal_the_rendered_ones_byte_for_byte():
    rendered = render_schemas()
    committed = {p.name: p.read_text(encoding="utf-8") for p in SCHEMAS.glob("*.schema.json")}
    assert sorted(committed) == sorted(rendered), "run `pbd schema --out schemas`"
    for name, text in rendered.items():
        assert committed[name] == text, f"{name} drifted from the models: run `pbd schema`"


@pytest.mark.parametrize("name", sorted(render_schemas()))
def test_schemas_are_valid_draft_2020_12(name):
    schema = json.loads(render_schemas()[name])
    assert schema["$schema"] == DRAFT
    assert schema["$id"] == name
    Draft202012Validator.check_schema(schema)


def _validator_for(example: Path) -> Draft202012Validator:
    doc = json.loads(example.read_text(encoding="utf-8"))
    assert "$schema" in doc, f"{example} must name its schema"
    schema_path = (example.parent / doc["$schema"]).resolve()
    assert schema_path.parent == SCHEMAS.resolve()
    return Draft202012Validator(json.loads(schema_path.read_text(encoding="utf-8")))


@pytest.mark.parametrize("example", EXAMPLE_FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_example_validates_against_its_schema(example):
    validator = _validator_for(example)
    errors = sorted(validator.iter_errors(json.loads(example.read_text())), key=str)
    assert errors == [], [e.message for e in errors]


@pytest.mark.parametrize(
    "damage",
    [
        lambda d: d.pop("schema_version"),
        lambda d: d.update(schema_version=2),
        lambda d: d.update(extra=1),
        lambda d: d["steps"][0].update(type="Teleport"),
        lambda d: d["steps"][0].update(timeout="15"),
        lambda d: d["steps"][0].update(timeout=True),
        lambda d: d["steps"].clear(),
    ],
)
def test_the_schema_rejects_what_the_loader_rejects(damage, tmp_path):
    example = ROOT / "examples" / "wafer_tray_stacking.json"
    doc = json.loads(example.read_text())
    damage(doc)
    assert list(_validator_for(example).iter_errors(doc))
    target = tmp_path / "task.json"
    target.write_text(json.dumps(doc))
    assert not validate_paths([target])[0].valid
