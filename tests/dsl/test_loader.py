"""Loading: every schema error of a file at once, each with its pointer and line:column."""

from __future__ import annotations

from pathlib import Path

import pytest

from pbd.dsl import InvalidFiles, load_task
from pbd.dsl.files import ObjectLibrary, TaskFile
from pbd.dsl.loader import FILE_KINDS, infer_kind, read_file

from .helpers import check, diagnostics, edit, minimal_task, position_of, report_of, write


def _load(path: Path):
    loaded = read_file(path, str(path))
    return loaded, path.read_text()


def _only(loaded, code: str):
    found = [d for d in loaded.diagnostics if d.code == code]
    assert len(found) == 1, loaded.diagnostics
    return found[0]


def _element_start(text: str, array_key: str, index: int) -> tuple[int, int]:
    """Position of the ``{`` opening element ``index`` of the array under ``array_key``.

    Counts braces after the key, so the elements before ``index`` must be flat objects.
    """
    at = text.index(f'"{array_key}"')
    for _ in range(index + 1):
        at = text.index("{", at + 1)
    return position_of(text, "{", nth=text.count("{", 0, at))


def test_the_examples_load_without_diagnostics(examples):
    for path in sorted(examples.rglob("*.json")):
        loaded, _ = _load(path)
        assert loaded.diagnostics == [], path
        assert loaded.model is not None


def test_deleted_required_top_level_field(examples):
    path = edit(examples / "wafer_tray_stacking.json", lambda d: d.pop("name"))
    loaded, _ = _load(path)
    d = _only(loaded, "missing-field")
    assert (d.pointer, d.line, d.column) == ("/name", 1, 1)
    assert d.message == "missing required field 'name'"
    assert loaded.model is None


def test_deleted_required_nested_field_points_at_its_parent(examples):
    path = edit(
        examples / "tasks" / "go_home.json", lambda d: d["poses"]["clear_above"].pop("position")
    )
    loaded, text = _load(path)
    d = _only(loaded, "missing-field")
    assert d.pointer == "/poses/clear_above/position"
    assert (d.line, d.column) == position_of(text, '"clear_above"')


def test_deleted_required_field_of_an_array_element(examples):
    path = edit(examples / "objects" / "trays.json", lambda d: d["objects"][0].pop("dimensions"))
    loaded, text = _load(path)
    d = _only(loaded, "missing-field")
    assert d.pointer == "/objects/0/dimensions"
    assert (d.line, d.column) == _element_start(text, "objects", 0)


def test_wrong_type(examples):
    path = edit(examples / "wafer_tray_stacking.json", lambda d: d["steps"][0].update(speed="fast"))
    loaded, text = _load(path)
    d = _only(loaded, "type")
    assert d.pointer == "/steps/0/speed"
    assert (d.line, d.column) == position_of(text, '"speed"')
    assert d.message == "expected a valid number, found 'fast'"


def test_wrong_type_inside_a_list(examples):
    def change(d):
        d["configurations"] = {"home": {"joints": [0.0, -0.785, "ninety"]}}

    loaded, text = _load(edit(examples / "wafer_tray_stacking.json", change))
    d = _only(loaded, "type")
    assert d.pointer == "/configurations/home/joints/2"
    assert (d.line, d.column) == position_of(text, '"ninety"')


def test_unknown_field_with_a_hint(examples):
    path = edit(examples / "wafer_tray_stacking.json", lambda d: d["steps"][0].update(sped=0.5))
    loaded, text = _load(path)
    d = _only(loaded, "unknown-field")
    assert d.pointer == "/steps/0/sped"
    assert (d.line, d.column) == position_of(text, '"sped"')
    assert d.message == "unknown field 'sped' (did you mean 'speed'?)"


def test_unknown_field_without_a_close_match(examples):
    path = edit(examples / "wafer_tray_stacking.json", lambda d: d.update(zzqqxx=1))
    d = _only(_load(path)[0], "unknown-field")
    assert d.message == "unknown field 'zzqqxx'"


def test_unknown_field_in_an_include_entry(examples):
    """Regression: the entry's union tag must not be mistaken for its 'include' key."""
    path = edit(examples / "wafer_tray_stacking.json", lambda d: d["objects"][0].update(extra=1))
    loaded, text = _load(path)
    d = _only(loaded, "unknown-field")
    assert d.pointer == "/objects/0/extra"
    assert (d.line, d.column) == position_of(text, '"extra"')


def test_missing_step_type(examples):
    path = edit(examples / "wafer_tray_stacking.json", lambda d: d["steps"][1].pop("type"))
    loaded, text = _load(path)
    d = _only(loaded, "step-type")
    assert d.pointer == "/steps/1"
    assert d.message.startswith("missing field 'type': expected one of Move, Grasp, Place")
    assert (d.line, d.column) == _element_start(text, "steps", 1)


def test_unknown_step_type_with_a_hint(examples):
    path = edit(
        examples / "wafer_tray_stacking.json", lambda d: d["steps"][1].update(type="Percieve")
    )
    loaded, text = _load(path)
    d = _only(loaded, "step-type")
    assert d.pointer == "/steps/1/type"
    assert (d.line, d.column) == position_of(text, '"type"', nth=1)
    assert "unknown step type 'Percieve'" in d.message
    assert d.message.endswith("(did you mean 'Perceive'?)")


def test_step_type_of_the_wrong_json_type(examples):
    path = edit(examples / "wafer_tray_stacking.json", lambda d: d["steps"][1].update(type=5))
    d = _only(_load(path)[0], "step-type")
    assert d.pointer == "/steps/1/type"


def test_non_unit_quaternion(examples):
    def change(d):
        d["poses"]["clear_above"]["orientation"]["w"] = 0.5

    loaded, text = _load(edit(examples / "tasks" / "go_home.json", change))
    d = _only(loaded, "quaternion")
    assert d.pointer == "/poses/clear_above/orientation"
    assert (d.line, d.column) == position_of(text, '"orientation"')
    assert "found norm 1.11803" in d.message


def test_a_step_level_rule_points_at_the_step(examples):
    """Regression: a model validator's error is the step's, not a made-up child pointer."""
    path = edit(examples / "wafer_tray_stacking.json", lambda d: d["steps"][0].update(to="x"))
    loaded, text = _load(path)
    d = _only(loaded, "value")
    assert d.pointer == "/steps/0"
    assert d.message.endswith("found configuration, to")
    assert (d.line, d.column) == _element_start(text, "steps", 0)


def test_a_value_out_of_bounds(examples):
    path = edit(examples / "wafer_tray_stacking.json", lambda d: d["steps"][0].update(speed=2))
    d = _only(_load(path)[0], "value")
    assert (d.pointer, d.message) == (
        "/steps/0/speed",
        "expected a number above 0 and at most 1, found 2",
    )


def test_every_error_of_a_file_at_once(examples):
    def change(d):
        d.pop("name")
        d["steps"][0]["speed"] = "fast"
        d["steps"][1]["type"] = "Percieve"
        d["steps"][2]["oops"] = 1

    loaded, _ = _load(edit(examples / "wafer_tray_stacking.json", change))
    assert sorted(d.pointer for d in loaded.diagnostics) == [
        "/name",
        "/steps/0/speed",
        "/steps/1/type",
        "/steps/2/oops",
    ]


def test_json_syntax_error_is_located(examples):
    path = examples / "wafer_tray_stacking.json"
    text = path.read_text().replace('"as": "tray",', '"as": "tray"', 1)
    path.write_text(text)
    loaded, _ = _load(path)
    d = _only(loaded, "json-syntax")
    assert (d.line, d.column) == position_of(text, '"order"')
    assert d.pointer == ""


def test_top_level_must_be_an_object(tmp_path):
    loaded, _ = _load(write(tmp_path / "a.json", [1, 2]))
    d = _only(loaded, "type")
    assert d.message == "expected a JSON object, found an array"


@pytest.mark.parametrize("kind", ["robot", ["task"], 3])
def test_unknown_kind(tmp_path, kind):
    loaded, text = _load(write(tmp_path / "a.json", minimal_task(kind=kind)))
    d = _only(loaded, "value")
    assert d.pointer == "/kind"
    assert d.message.startswith("expected kind one of")
    assert (d.line, d.column) == position_of(text, '"kind"')


def test_not_utf8(tmp_path):
    path = tmp_path / "a.json"
    path.write_bytes(b'{"name": "\xff"}')
    d = _only(read_file(path), "encoding")
    assert d.line == 1


def test_duplicate_key_warns_and_the_last_one_wins(tmp_path):
    path = tmp_path / "a.json"
    path.write_text(
        '{"schema_version": 1, "name": "a", "name": "b",\n'
        ' "steps": [{"type": "Wait", "duration": 1}]}'
    )
    loaded, text = _load(path)
    d = _only(loaded, "duplicate-key")
    assert (d.severity, d.pointer) == ("warning", "/name")
    assert (d.line, d.column) == position_of(text, '"name"', nth=1)
    assert isinstance(loaded.model, TaskFile)
    assert loaded.model.name == "b"
    assert check(path)[0].valid
    assert not check(path, strict=True)[0].valid


def test_no_duplicate_key_warning_for_distinct_keys(examples):
    assert diagnostics(check(examples / "wafer_tray_stacking.json"), "duplicate-key") == []


def test_semantic_checks_wait_for_the_schema(examples):
    """A schema error hides the semantic ones of the same file (schema errors first)."""

    def change(d):
        d["steps"][0]["speed"] = "fast"
        perceive = next(s for s in d["steps"] if s["type"] == "Perceive")
        perceive["objects"] = ["no_such_object"]

    path = edit(examples / "wafer_tray_stacking.json", change)
    assert {d.code for d in report_of(check(path), path).diagnostics} == {"type"}
    edit(path, lambda d: d["steps"][0].update(speed=0.5))
    assert {d.code for d in report_of(check(path), path).diagnostics} == {"unknown-object"}


@pytest.mark.parametrize(
    ("raw", "kind"),
    [
        ({"kind": "objects", "steps": []}, "objects"),
        ({"steps": []}, "task"),
        ({"name": "x"}, "task"),
        ({"objects": []}, "objects"),
        ({}, "objects"),
        ({"robot": {}}, "cell"),
        ({"kind": "task", "robot": {}}, "task"),
        ([], None),
    ],
)
def test_kind_inference(raw, kind):
    assert infer_kind(raw, FILE_KINDS) == kind


def test_kind_inference_loads_the_right_model(tmp_path):
    lib = {"schema_version": 1, "objects": [{"include": "x.json"}]}
    loaded, _ = _load(write(tmp_path / "lib.json", lib))
    assert (loaded.kind, type(loaded.model)) == ("objects", ObjectLibrary)
    loaded, _ = _load(write(tmp_path / "task.json", minimal_task()))
    assert (loaded.kind, type(loaded.model)) == ("task", TaskFile)


def test_an_unreadable_path_is_a_diagnostic(tmp_path):
    d = _only(read_file(tmp_path), "read")
    assert (d.severity, d.pointer, d.line) == ("error", "", 1)


def test_load_task_returns_the_resolved_task(examples):
    resolved, reports = load_task(examples / "wafer_tray_stacking.json")
    assert resolved.task.name == "wafer_tray_stacking"
    assert {"wafer_tray", "stack_plate"} <= set(resolved.objects)
    assert Path(reports[0].file).name == "wafer_tray_stacking.json"
    assert [rt.task.name for rt in resolved.includes.values()] == ["go_home"]


def test_load_task_raises_with_the_reports(examples):
    path = edit(examples / "wafer_tray_stacking.json", lambda d: d.pop("name"))
    with pytest.raises(InvalidFiles) as info:
        load_task(path)
    assert "error[missing-field]" in str(info.value)
    assert not info.value.reports[0].valid


def test_load_task_of_a_library_is_a_kind_error(examples):
    with pytest.raises(InvalidFiles) as info:
        load_task(examples / "objects" / "trays.json")
    (report,) = info.value.reports
    assert [d.code for d in report.diagnostics] == ["kind"]


def test_an_out_of_range_value_names_the_allowed_range(examples):
    path = edit(
        examples / "wafer_tray_stacking.json",
        lambda d: d["steps"].insert(0, {"type": "Perceive", "min_confidence": 1.5}),
    )
    d = _only(_load(path)[0], "value")
    assert (d.pointer, d.message) == (
        "/steps/0/min_confidence",
        "expected a number at least 0 and at most 1, found 1.5",
    )


def test_an_empty_list_that_needs_items_says_how_many(examples):
    path = edit(examples / "wafer_tray_stacking.json", lambda d: d.update(steps=[]))
    d = _only(_load(path)[0], "value")
    assert (d.pointer, d.message) == ("/steps", "expected at least 1 item(s), found none")
