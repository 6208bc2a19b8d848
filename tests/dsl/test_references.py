"""Semantic checks of references and includes: a failing and a passing case each."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest

from .helpers import (
    EXAMPLES,
    check,
    codes,
    diagnostics,
    edit,
    minimal_task,
    pose,
    read,
    report_of,
    write,
)

STACKING = "wafer_tray_stacking.json"


def _with_steps(examples: Path, *steps: dict, name: str = STACKING) -> Path:
    return edit(examples / name, lambda d: d["steps"].extend(copy.deepcopy(steps)))


def _one(path: Path, code: str, *, strict: bool = False):
    reports = check(path, strict=strict)
    found = diagnostics(reports, code)
    assert len(found) == 1, diagnostics(reports)
    return found[0], reports


def _codes_of(path: Path) -> set[str]:
    return codes(check(path))


def _appended(examples: Path) -> int:
    return len(read(examples / STACKING)["steps"])


def test_every_example_is_clean(examples):
    paths = sorted(examples.rglob("*.json"))
    reports = check(*paths, strict=True)
    assert all(r.valid for r in reports), diagnostics(reports)
    assert diagnostics(reports) == []


# -- objects and instances ------------------------------------------------------------


def test_unknown_object(examples):
    i = _appended(examples)
    path = _with_steps(examples, {"type": "Grasp", "object": "nothing"})
    d, reports = _one(path, "unknown-object")
    assert (d.severity, d.pointer) == ("error", f"/steps/{i}/object")
    assert "known types: inspection_fixture, stack_plate, wafer_tray" in d.message
    assert not report_of(reports, path).valid


def test_known_object_passes(examples):
    path = _with_steps(examples, {"type": "Grasp", "object": "wafer_tray"})
    assert "unknown-object" not in _codes_of(path)


def test_unknown_instance(examples):
    i = _appended(examples)
    path = _with_steps(examples, {"type": "LookAt", "object": "wafer_tray#9"})
    d, _ = _one(path, "unknown-instance")
    assert d.pointer == f"/steps/{i}/object"
    assert "tag 9 is not one of the ids of 'wafer_tray' [1, 2, 3, 4, 5, 6]" in d.message


def test_known_instance_passes(examples):
    path = _with_steps(examples, {"type": "LookAt", "object": "wafer_tray#6"})
    assert _codes_of(path) == set()


def test_unbound_variable(examples):
    i = _appended(examples)
    path = _with_steps(examples, {"type": "Grasp", "object": "$tray"})
    d, _ = _one(path, "unbound-variable")
    assert d.pointer == f"/steps/{i}/object"
    assert "bound here: none" in d.message


def test_variable_bound_by_an_enclosing_foreach_passes(examples):
    each = {
        "type": "ForEach",
        "object": "wafer_tray",
        "as": "t",
        "steps": [{"type": "Sequence", "steps": [{"type": "Grasp", "object": "$t"}]}],
    }
    assert _codes_of(_with_steps(examples, each)) == set()


def test_variable_of_a_sibling_foreach_is_not_in_scope(examples):
    each = {
        "type": "ForEach",
        "object": "wafer_tray",
        "as": "t",
        "steps": [{"type": "Wait", "duration": 1}],
    }
    path = _with_steps(examples, each, {"type": "Grasp", "object": "$t"})
    assert "unbound-variable" in _codes_of(path)


def test_unknown_object_type_of_a_foreach(examples):
    i = _appended(examples)
    each = {
        "type": "ForEach",
        "object": "ghost",
        "as": "g",
        "steps": [{"type": "Wait", "duration": 1}],
    }
    d, _ = _one(_with_steps(examples, each), "unknown-object-type")
    assert d.pointer == f"/steps/{i}/object"


# -- frames, configurations, named poses -----------------------------------------------


def test_unknown_frame(examples):
    i = _appended(examples)
    path = _with_steps(examples, {"type": "Move", "pose": pose("moon", (0.4, 0, 0.3))})
    d, _ = _one(path, "unknown-frame")
    assert d.pointer == f"/steps/{i}/pose/frame"


def test_unknown_frame_of_a_named_pose_and_a_point(examples):
    def change(d):
        d.setdefault("poses", {})["p"] = pose("object", (0, 0, 0))
        d["steps"].append(
            {"type": "LookAt", "point": {"frame": "target", "position": {"x": 0, "y": 0, "z": 0}}}
        )

    i = _appended(examples)
    found = diagnostics(check(edit(examples / STACKING, change)), "unknown-frame")
    assert sorted(d.pointer for d in found) == ["/poses/p/frame", f"/steps/{i}/point/frame"]


@pytest.mark.parametrize("frame", ["world", "base", "tcp", "flange", "stack_plate", "wafer_tray#2"])
def test_known_frames_pass(examples, frame):
    path = _with_steps(examples, {"type": "Move", "pose": pose(frame, (0.0, 0, 0.1))})
    assert _codes_of(path) == set()


def test_object_frame_with_an_unknown_instance(examples):
    path = _with_steps(examples, {"type": "Move", "pose": pose("wafer_tray#7", (0, 0, 0.1))})
    assert _codes_of(path) == {"unknown-instance"}


def test_variable_frame_inside_a_foreach_passes(examples):
    each = {
        "type": "ForEach",
        "object": "wafer_tray",
        "as": "t",
        "steps": [{"type": "Move", "pose": pose("$t", (0, 0, 0.1))}],
    }
    assert _codes_of(_with_steps(examples, each)) == set()


def test_a_configuration_the_task_does_not_define_is_the_cells(examples):
    """Without a cell nothing can say it is missing (tests/bt/test_any_arm.py checks with one)."""
    assert _codes_of(_with_steps(examples, {"type": "Move", "configuration": "park"})) == set()


def test_known_configuration_passes(examples):
    assert _codes_of(_with_steps(examples, {"type": "Move", "configuration": "home"})) == set()


def test_unknown_named_pose_of_move_and_place(examples):
    i = _appended(examples)
    path = _with_steps(
        examples,
        {"type": "Move", "to": "nope"},
        {"type": "Place", "object": "wafer_tray", "at": "nope"},
    )
    found = diagnostics(check(path), "unknown-named-pose")
    assert sorted(d.pointer for d in found) == [f"/steps/{i}/to", f"/steps/{i + 1}/at"]


def test_known_named_pose_passes(examples):
    def change(d):
        d.setdefault("poses", {})["above"] = pose(
            "base", (0.4, 0, 0.4), {"x": 1, "y": 0, "z": 0, "w": 0}
        )
        d["steps"] += [
            {"type": "Move", "to": "above"},
            {"type": "Place", "object": "wafer_tray", "at": "above"},
        ]

    assert _codes_of(edit(examples / STACKING, change)) == set()


# -- taught primitives ----------------------------------------------------------------------


def test_no_grasp(examples):
    i = _appended(examples)
    d, _ = _one(_with_steps(examples, {"type": "Grasp", "object": "stack_plate"}), "no-grasp")
    assert d.pointer == f"/steps/{i}/object"


def test_grasp_of_a_taught_object_passes(examples):
    assert _codes_of(_with_steps(examples, {"type": "Grasp", "object": "wafer_tray#1"})) == set()


def test_no_placement_on_a_target(examples):
    i = _appended(examples)
    step = {"type": "Place", "object": "stack_plate", "on": "wafer_tray"}
    d, _ = _one(_with_steps(examples, step), "no-placement")
    assert d.pointer == f"/steps/{i}/on"
    assert "place_on has: none" in d.message


def _without_placement(examples: Path, target: str) -> None:
    edit(examples / "objects/trays.json", lambda d: d["objects"][0]["place_on"].pop(target))


def test_no_placement_for_stacking_on_its_own_kind(examples):
    """``stack`` also needs a placement of the object on its own type."""
    _without_placement(examples, "wafer_tray")
    step = {"type": "Place", "object": "wafer_tray", "on": "stack_plate", "stack": True}
    found = diagnostics(check(_with_steps(examples, step)), "no-placement")
    assert found, "the example's own stacking step needs the same placement"
    assert all("on 'wafer_tray'" in d.message for d in found)


def test_no_placement_at_a_named_pose(examples):
    _without_placement(examples, "table")

    def change(d):
        d.setdefault("poses", {})["spot"] = pose("world", (0.5, 0, 0))
        d["steps"].append({"type": "Place", "object": "wafer_tray", "at": "spot"})

    d, _ = _one(edit(examples / STACKING, change), "no-placement")
    assert "'table'" in d.message
    assert d.pointer.endswith("/at")


def test_taught_placements_pass(examples):
    steps = [
        {"type": "Place", "object": "wafer_tray", "on": "stack_plate", "stack": True},
        {"type": "Place", "object": "wafer_tray", "on": "inspection_fixture"},
    ]
    assert _codes_of(_with_steps(examples, *steps)) == set()


# -- composition warnings -----------------------------------------------------------------


def test_single_alternative_warns(examples):
    i = _appended(examples)
    fallback = {"type": "Fallback", "alternatives": [{"type": "Wait", "duration": 1}]}
    path = _with_steps(examples, fallback)
    d, reports = _one(path, "single-alternative")
    assert (d.severity, d.pointer) == ("warning", f"/steps/{i}/alternatives")
    assert report_of(reports, path).valid
    assert not report_of(check(path, strict=True), path).valid


def test_two_alternatives_do_not_warn(examples):
    wait = {"type": "Wait", "duration": 1}
    path = _with_steps(examples, {"type": "Fallback", "alternatives": [wait, wait]})
    assert _codes_of(path) == set()


def _nested_foreach(inner_var: str) -> dict:
    inner = {
        "type": "ForEach",
        "object": "wafer_tray",
        "as": inner_var,
        "steps": [{"type": "Grasp", "object": f"${inner_var}"}],
    }
    return {"type": "ForEach", "object": "stack_plate", "as": "t", "steps": [inner]}


def test_shadowed_variable_warns(examples):
    i = _appended(examples)
    d, _ = _one(_with_steps(examples, _nested_foreach("t")), "shadowed-variable")
    assert (d.severity, d.pointer) == ("warning", f"/steps/{i}/steps/0/as")


def test_distinct_variables_do_not_warn(examples):
    assert _codes_of(_with_steps(examples, _nested_foreach("u"))) == set()


def _fixture_object(name: str, tag_id: int) -> dict:
    """A plate-like object type (no taught primitives) with one tag id."""
    fixture = copy.deepcopy(read(EXAMPLES / "objects/trays.json")["objects"][1])
    assert fixture["name"] == "stack_plate"
    fixture["name"] = name
    fixture["tags"][0]["ids"] = [tag_id]
    return fixture


def test_unused_inline_object_warns(examples):
    path = edit(examples / STACKING, lambda d: d["objects"].append(_fixture_object("spare", 40)))
    d, _ = _one(path, "unused-object")
    assert (d.severity, d.pointer) == ("warning", "/objects/1")


def test_used_inline_object_does_not_warn(examples):
    def change(d):
        d["objects"].append(_fixture_object("spare", 40))
        d["steps"].append({"type": "Perceive", "objects": ["spare"]})

    assert _codes_of(edit(examples / STACKING, change)) == set()


def test_unused_library_objects_do_not_warn(examples):
    """Libraries are shared: the task need not use every type they define."""
    used = {"wafer_tray", "stack_plate"}
    defined = {o["name"] for o in read(examples / "objects/trays.json")["objects"]}
    assert defined - used  # the stacking task leaves some library types unused
    assert _codes_of(examples / STACKING) == set()


def test_duplicate_object(examples):
    path = edit(
        examples / STACKING, lambda d: d["objects"].append(_fixture_object("wafer_tray", 40))
    )
    d, _ = _one(path, "duplicate-object")
    assert (d.pointer, d.severity) == ("/objects/1", "error")


def test_duplicate_tag(examples):
    path = edit(examples / STACKING, lambda d: d["objects"].append(_fixture_object("spare", 3)))
    d, _ = _one(path, "duplicate-tag")
    assert d.pointer == "/objects/1"
    assert "tag ids [3] of 'spare' are also used by 'wafer_tray'" in d.message


def test_distinct_names_and_tags_pass(examples):
    def change(d):
        d["objects"].append(_fixture_object("spare", 41))
        d["steps"].append({"type": "LookAt", "object": "spare#41"})

    assert _codes_of(edit(examples / STACKING, change)) == set()


# -- includes -----------------------------------------------------------------------------


def test_include_missing_for_a_task_and_for_objects(examples):
    i = _appended(examples)

    def change(d):
        d["objects"].append({"include": "objects/nope.json"})
        d["steps"].append({"type": "Include", "task": "tasks/nope.json"})

    found = diagnostics(check(edit(examples / STACKING, change)), "include-missing")
    assert sorted(d.pointer for d in found) == ["/objects/1/include", f"/steps/{i}/task"]


def test_include_with_an_unusable_name_is_missing_not_a_crash(examples):
    path = _with_steps(examples, {"type": "Include", "task": "x" * 5000})
    assert _codes_of(path) == {"include-missing"}


def test_includes_resolve_relative_to_the_including_file(examples):
    reports = check(examples / STACKING)
    files = {Path(r.file).resolve() for r in reports}
    assert files == {
        (examples / STACKING).resolve(),
        (examples / "objects/trays.json").resolve(),
        (examples / "tasks/go_home.json").resolve(),
    }


def test_task_include_cycle(examples):
    tasks = examples / "tasks"
    write(tasks / "a.json", minimal_task(name="a", steps=[{"type": "Include", "task": "b.json"}]))
    write(tasks / "b.json", minimal_task(name="b", steps=[{"type": "Include", "task": "a.json"}]))
    d, reports = _one(tasks / "a.json", "include-cycle")
    assert (d.pointer, Path(d.file).name) == ("/steps/0/task", "b.json")
    assert not report_of(reports, tasks / "b.json").valid


def test_task_including_itself(examples):
    i = _appended(examples)
    d, _ = _one(_with_steps(examples, {"type": "Include", "task": STACKING}), "include-cycle")
    assert d.pointer == f"/steps/{i}/task"


def test_object_include_cycle(examples):
    lib = examples / "objects"
    write(
        lib / "b.json",
        {"schema_version": 1, "kind": "objects", "objects": [{"include": "trays.json"}]},
    )
    edit(lib / "trays.json", lambda d: d["objects"].append({"include": "b.json"}))
    reports = check(examples / STACKING)
    found = diagnostics(reports, "include-cycle")
    assert len(found) == 1, diagnostics(reports)
    assert found[0].pointer.endswith("/include")
    # Regression: the cycle does not also define every type twice.
    assert diagnostics(reports, "duplicate-object") == []


def test_shared_includes_are_not_a_cycle(examples):
    """A diamond (two tasks including the same task) is fine."""
    tasks = examples / "tasks"
    write(
        tasks / "twice.json",
        minimal_task(name="twice", steps=[{"type": "Include", "task": "go_home.json"}] * 2),
    )
    path = _with_steps(examples, {"type": "Include", "task": "tasks/twice.json"})
    assert _codes_of(path) == set()


def test_include_kind_for_a_step_and_for_objects(examples):
    i = _appended(examples)

    def change(d):
        d["objects"].append({"include": "tasks/go_home.json"})
        d["steps"].append({"type": "Include", "task": "objects/parts.json"})

    found = diagnostics(check(edit(examples / STACKING, change)), "include-kind")
    assert sorted(d.pointer for d in found) == ["/objects/1/include", f"/steps/{i}/task"]


def test_errors_of_an_included_file_land_in_that_file(examples):
    edit(examples / "tasks/go_home.json", lambda d: d["steps"].append({"type": "Move", "to": "x"}))
    reports = check(examples / STACKING)
    assert report_of(reports, examples / STACKING).valid
    bad = report_of(reports, examples / "tasks/go_home.json")
    assert not bad.valid
    assert [d.code for d in bad.diagnostics] == ["unknown-named-pose"]


def test_an_invalid_included_file_is_reported_once(examples):
    edit(examples / "objects/trays.json", lambda d: d["objects"][0].pop("dimensions"))
    reports = check(examples / STACKING, examples / "machine_tending.json")
    assert len(diagnostics(reports, "missing-field")) == 1
    assert not report_of(reports, examples / "objects/trays.json").valid


@pytest.mark.parametrize(
    ("breakage", "code"),
    [
        (
            lambda root: edit(root / "objects/trays.json", lambda d: d["objects"][0].pop("name")),
            "include-invalid",
        ),
        (lambda root: (root / "objects/trays.json").write_text('{"objects": ['), "include-invalid"),
        (lambda root: (root / "objects/trays.json").unlink(), "include-missing"),
    ],
    ids=["schema-invalid", "syntax", "missing"],
)
def test_a_broken_library_is_one_error_in_the_task_not_a_cascade(examples, breakage, code):
    """Regression: every reference to the library's types used to fail as well."""
    breakage(examples)
    task = report_of(check(examples / STACKING), examples / STACKING)
    assert [(d.code, d.pointer) for d in task.diagnostics] == [(code, "/objects/0/include")]
    assert not task.valid


def test_a_library_including_a_broken_library_is_invalid_too(examples):
    lib = examples / "objects"
    write(lib / "outer.json", {"schema_version": 1, "objects": [{"include": "trays.json"}]})
    edit(lib / "trays.json", lambda d: d["objects"][0].pop("name"))
    path = edit(examples / STACKING, lambda d: d["objects"][0].update(include="objects/outer.json"))
    reports = check(path)
    assert [d.code for d in report_of(reports, lib / "outer.json").diagnostics] == [
        "include-invalid"
    ]
    assert [d.code for d in report_of(reports, path).diagnostics] == ["include-invalid"]


def test_a_valid_library_gives_no_include_invalid(examples):
    assert "include-invalid" not in _codes_of(examples / STACKING)


def test_references_still_fail_when_the_libraries_are_fine(examples):
    path = _with_steps(examples, {"type": "Grasp", "object": "nothing"})
    assert "unknown-object" in _codes_of(path)


def test_a_variable_of_an_unknown_foreach_type_is_reported_once(examples):
    each = {
        "type": "ForEach",
        "object": "ghost",
        "as": "g",
        "steps": [{"type": "Grasp", "object": "$g"}],
    }
    found = diagnostics(check(_with_steps(examples, each)))
    assert [d.code for d in found] == ["unknown-object-type"]


# -- cell scenes ------------------------------------------------------------------------------

CELL = "cells/sim_panda.json"


def _cell_instance(examples: Path, **change) -> list:
    path = edit(examples / CELL, lambda d: d["scene"]["instances"][0].update(change))
    return [(d.code, d.pointer) for d in report_of(check(path), path).diagnostics]


def test_a_cell_with_a_broken_library_reports_only_the_include(examples):
    edit(examples / "objects/trays.json", lambda d: d["objects"][0].pop("name"))
    path = examples / CELL
    assert [d.code for d in report_of(check(path), path).diagnostics] == ["include-invalid"]


def test_the_example_cell_scene_is_clean(examples):
    assert _cell_instance(examples) == []


def test_a_cell_instance_of_an_unknown_type(examples):
    found = _cell_instance(examples, type="ghost")
    assert found == [("unknown-object", "/scene/instances/0/type")]


def test_a_cell_instance_with_a_foreign_tag(examples):
    found = _cell_instance(examples, tag_id=99)
    assert found == [("unknown-instance", "/scene/instances/0/tag_id")]


def test_a_cell_instance_pose_must_be_in_world(examples):
    found = _cell_instance(examples, pose=pose("base", (0.5, 0.0, 0.0)))
    assert found == [("frame", "/scene/instances/0/pose/frame")]
