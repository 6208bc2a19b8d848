"""``docs/task-language.md`` agrees with the models, the diagnostics and the examples.

The doc's field tables are parsed and compared with the pydantic models (and
so with the schemas generated from them); its code table with the codes the
checks emit; its worked example with the example files and the validator's
real output.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from pydantic import BaseModel, TypeAdapter

from pbd.dsl import files, geometry_types, objects, rules, steps, validate_paths

from .helpers import EXAMPLES, REPO, copy_examples, edit, read

DOC = REPO / "docs" / "task-language.md"

MODELS: dict[str, type[BaseModel]] = {
    cls.__name__: cls
    for cls in (
        files.TaskFile,
        files.ObjectLibrary,
        files.JointConfiguration,
        rules.FrameRules,
        geometry_types.Pose,
        geometry_types.Point,
        geometry_types.Vector3,
        geometry_types.Quaternion,
        objects.ObjectType,
        objects.Dimensions,
        objects.Fragility,
        objects.TagFace,
        objects.GraspParams,
        objects.GripperSettings,
        objects.PressureRange,
        objects.PlaceParams,
        objects.Provenance,
        objects.ObjectsInclude,
        steps.Tolerance,
        *(getattr(steps, name) for name in steps.STEP_TYPES),
    )
}

# Codes built at run time rather than written out as literals in the checks.
DERIVED_CODES = {
    ("error", f"{pose}-{rule}")
    for pose in ("pre-grasp", "pre-place")
    for rule in ("axis", "standoff", "orientation")
} | {
    ("error", "post-grasp-retreat"),
    ("error", "post-place-retreat"),
    ("error", "joint-count"),  # pbd/bt/joint_checks.py: joint_problem returns the code
    ("error", "joint-limits"),
    ("error", "unknown-named-pose"),
    ("error", "unknown-object-type"),
    ("error", "quaternion"),
}
CODE_SOURCES = [
    *sorted((REPO / "pbd" / "dsl").glob("*.py")),
    REPO / "pbd/bt/reachability.py",
    REPO / "pbd/bt/joint_checks.py",
    REPO / "pbd/bt/clearance_check.py",
]


def _text() -> str:
    return DOC.read_text(encoding="utf-8")


def _sections(text: str) -> dict[str, str]:
    """Heading's first word -> the body up to the next heading."""
    out: dict[str, str] = {}
    parts = re.split(r"^#{2,4} ", text, flags=re.M)
    for part in parts[1:]:
        title, _, body = part.partition("\n")
        word = title.split()[0].strip("`")
        if word in MODELS or word == "Diagnostic":
            assert word not in out, f"two sections start with {word!r}"
        out.setdefault(word, body)
    return out


def _table(body: str) -> list[dict[str, str]]:
    """The first markdown table of ``body``, as rows keyed by header."""
    lines = [ln for ln in body.splitlines() if ln.startswith("|")]
    cells = [[c.strip() for c in ln.strip().strip("|").split("|")] for ln in lines]
    header, rows = cells[0], cells[2:]
    return [dict(zip(header, row, strict=True)) for row in rows]


def _unquote(cell: str) -> str:
    match = re.fullmatch(r"`([^`]*)`", cell)
    assert match, f"expected a `code` cell, found {cell!r}"
    return match.group(1)


def test_every_model_has_a_field_table():
    sections = _sections(_text())
    missing = sorted(set(MODELS) - set(sections))
    assert missing == [], f"no section for {missing}"


@pytest.mark.parametrize("name", sorted(MODELS))
def test_field_table_matches_the_model(name):
    model = MODELS[name]
    rows = _table(_sections(_text())[name])
    documented = {_unquote(r["field"]): r["default"] for r in rows}
    fields = {(f.alias or n): f for n, f in model.model_fields.items()}
    assert sorted(documented) == sorted(fields), f"{name}: fields differ"
    for key, field in fields.items():
        cell = documented[key]
        if field.is_required():
            assert cell == "required", f"{name}.{key} is required"
            continue
        assert cell != "required", f"{name}.{key} has a default"
        default = field.get_default(call_default_factory=True)
        written = TypeAdapter(field.annotation).validate_python(json.loads(_unquote(cell)))
        assert written == default, f"{name}.{key}: doc says {cell}, model says {default!r}"


def _emitted_codes() -> set[tuple[str, str]]:
    pattern = re.compile(r'\(\s*"(error|warning)",\s*"([a-z][a-z0-9-]*)"')
    found: set[tuple[str, str]] = set()
    for path in CODE_SOURCES:
        found |= set(pattern.findall(path.read_text(encoding="utf-8")))
    return found | DERIVED_CODES


def test_the_code_table_lists_every_code_with_its_severity():
    rows = _table(_sections(_text())["Diagnostic"])
    documented = {(r["severity"], _unquote(r["code"])) for r in rows}
    assert len(rows) == len(documented), "a code is listed twice"
    assert documented == _emitted_codes()


def test_every_json_block_parses():
    blocks = re.findall(r"```json\n(.*?)```", _text(), flags=re.S)
    assert len(blocks) >= 4
    for block in blocks:
        json.loads(block)


def _json_blocks() -> list:
    return [json.loads(b) for b in re.findall(r"```json\n(.*?)```", _text(), flags=re.S)]


def test_the_worked_example_quotes_the_trays_grasp():
    grasp = read(EXAMPLES / "objects/trays.json")["objects"][0]["grasp"]
    quoted = [b for b in _json_blocks() if isinstance(b, dict) and "pre_grasp" in b]
    assert quoted == [grasp]


def test_the_worked_example_quotes_the_tasks_steps():
    steps_ = read(EXAMPLES / "wafer_tray_stacking.json")["steps"]
    (quoted,) = [b for b in _json_blocks() if isinstance(b, list)]
    assert quoted == steps_[len(steps_) - len(quoted) :]
    assert len(quoted) >= 3


def test_the_worked_example_output_is_what_the_validator_prints(tmp_path, monkeypatch):
    """Apply the two mistakes the doc describes and compare the output it shows."""
    root = copy_examples(tmp_path)

    def off_axis(d):
        d["objects"][0]["grasp"]["pre_grasp"]["position"]["x"] = 0.01

    def misspell(d):
        each = next(s for s in d["steps"] if s["type"] == "ForEach")
        each["steps"][0]["steps"][1]["on"] = "stack_plat"

    edit(root / "objects/trays.json", off_axis)
    edit(root / "wafer_tray_stacking.json", misspell)
    monkeypatch.chdir(tmp_path)
    reports = validate_paths([Path("examples/wafer_tray_stacking.json")])
    printed = [d.format_text() for r in reports for d in r.diagnostics]
    blocks = re.findall(r"```text\n(.*?)```", _text(), flags=re.S)
    (shown,) = [b for b in blocks if "stack_plat'" in b]
    assert shown.splitlines() == printed


def test_the_doc_states_the_quaternion_tolerance():
    assert f"**{geometry_types.QUATERNION_TOLERANCE}**" in _text()


def test_the_listed_step_types_are_the_models():
    sections = _sections(_text())
    assert all(name in sections for name in steps.STEP_TYPES)


def test_the_frame_rules_snippet_is_valid():
    (snippet,) = [b for b in _json_blocks() if isinstance(b, dict) and "frame_rules" in b]
    overridden = rules.FrameRules.model_validate(snippet["frame_rules"])
    assert overridden != rules.FrameRules()
