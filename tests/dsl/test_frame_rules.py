"""The grasp and place frame rules, on the example wafer tray: a failing and a passing case each.

The tray's grasp (``examples/objects/trays.json``) is a top-down grasp: TCP z
(the approach) points down the object's -z, fingers close along the object's y
(60 mm across), grasp 12.5 mm above the tray's bottom, pre- and post-grasp
100 mm above it.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from pbd import geometry

from .helpers import check, edit, quat_of, report_of

TRAY = "/objects/0"
GRASP = f"{TRAY}/grasp"
PLATE = f"{TRAY}/place_on/stack_plate"
TOP_DOWN = geometry.axis_angle([1.0, 0.0, 0.0], math.pi)


def _library(examples: Path) -> Path:
    return examples / "objects" / "trays.json"


def _tray(examples: Path, change=None, rules: dict | None = None):
    """Diagnostics of the tray library after ``change(tray_dict)`` and frame_rules ``rules``."""

    def apply(doc):
        if change is not None:
            change(doc["objects"][0])
        if rules is not None:
            doc["frame_rules"] = rules

    path = edit(_library(examples), apply)
    return report_of(check(path), path)


def _found(report, code: str) -> list[tuple[str, str]]:
    return [(d.severity, d.pointer) for d in report.diagnostics if d.code == code]


def _set(tray: dict, pointer: str, value) -> None:
    *parents, leaf = pointer.strip("/").split("/")
    node = tray
    for key in parents:
        node = node[int(key)] if isinstance(node, list) else node[key]
    node[leaf] = value


def test_the_example_tray_obeys_every_rule(examples):
    report = _tray(examples)
    assert report.valid and report.diagnostics == []


# -- frames -------------------------------------------------------------------------------


def test_grasp_poses_must_be_in_the_object_frame(examples):
    report = _tray(examples, lambda t: _set(t, "grasp/post_grasp/frame", "world"))
    assert _found(report, "frame") == [("error", f"{GRASP}/post_grasp/frame")]
    assert {d.code for d in report.diagnostics} == {"frame"}  # geometry skipped


def test_place_poses_must_be_in_the_target_frame(examples):
    report = _tray(examples, lambda t: _set(t, "place_on/stack_plate/place/frame", "object"))
    assert _found(report, "frame") == [("error", f"{PLATE}/place/frame")]


def test_tag_pose_must_be_in_the_object_frame(examples):
    report = _tray(examples, lambda t: _set(t, "tags/0/pose/frame", "world"))
    assert _found(report, "frame") == [("error", f"{TRAY}/tags/0/pose/frame")]


# -- pre-grasp ------------------------------------------------------------------------------


@pytest.mark.parametrize(("offset", "fails"), [(0.0015, False), (0.0025, True), (0.01, True)])
def test_pre_grasp_axis(examples, offset, fails):
    report = _tray(examples, lambda t: _set(t, "grasp/pre_grasp/position/x", offset))
    expected = [("error", f"{GRASP}/pre_grasp/position")] if fails else []
    assert _found(report, "pre-grasp-axis") == expected
    assert report.valid is not fails


@pytest.mark.parametrize(
    ("z", "fails"),
    [
        (0.0125 + 0.011, False),
        (0.0125 + 0.29, False),
        (0.0125 + 0.005, True),
        (0.0125 + 0.35, True),
    ],
)
def test_pre_grasp_standoff(examples, z, fails):
    report = _tray(examples, lambda t: _set(t, "grasp/pre_grasp/position/z", z))
    expected = [("error", f"{GRASP}/pre_grasp/position")] if fails else []
    assert _found(report, "pre-grasp-standoff") == expected


def test_pre_grasp_behind_the_object_fails_the_standoff(examples):
    report = _tray(examples, lambda t: _set(t, "grasp/pre_grasp/position/z", -0.05))
    assert _found(report, "pre-grasp-standoff") == [("error", f"{GRASP}/pre_grasp/position")]
    assert "-62.5 mm" in report.diagnostics[0].message


@pytest.mark.parametrize(("degrees", "fails"), [(1.5, False), (3.0, True), (90.0, True)])
def test_pre_grasp_orientation(examples, degrees, fails):
    turned = TOP_DOWN @ geometry.axis_angle([0.0, 0.0, 1.0], math.radians(degrees))
    report = _tray(examples, lambda t: _set(t, "grasp/pre_grasp/orientation", quat_of(turned)))
    expected = [("error", f"{GRASP}/pre_grasp/orientation")] if fails else []
    assert _found(report, "pre-grasp-orientation") == expected


# -- post-grasp -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("position", "fails"),
    [
        ({"x": 0.0, "y": 0.0, "z": 0.0125 + 0.02}, False),  # straight up
        ({"x": 0.05, "y": 0.0, "z": 0.0125 + 0.02}, False),  # up and aside
        ({"x": 0.0, "y": 0.0, "z": 0.0125}, True),  # stays at the grasp
        ({"x": 0.0, "y": 0.0, "z": 0.0125 + 0.005}, True),  # too little
        ({"x": 0.05, "y": 0.0, "z": 0.0125}, True),  # only sideways
        ({"x": 0.0, "y": 0.0, "z": -0.05}, True),  # into the table
    ],
)
def test_post_grasp_retreat(examples, position, fails):
    report = _tray(examples, lambda t: _set(t, "grasp/post_grasp/position", position))
    expected = [("error", f"{GRASP}/post_grasp/position")] if fails else []
    assert _found(report, "post-grasp-retreat") == expected


# -- gripper and pressure -------------------------------------------------------------------


@pytest.mark.parametrize(
    ("width", "words"),
    [(0.063, None), (0.079, None), (0.061, "does not clear"), (0.085, "exceeds the gripper")],
)
def test_opening_width(examples, width, words):
    report = _tray(examples, lambda t: _set(t, "grasp/gripper/opening_width", width))
    found = [d for d in report.diagnostics if d.code == "opening-width"]
    if words is None:
        assert found == []
    else:
        assert [d.pointer for d in found] == [f"{GRASP}/gripper/opening_width"]
        assert words in found[0].message


def test_opening_width_is_measured_across_the_fingers(examples):
    """Turning the grasp 90 deg about the approach puts the tray's 120 mm side between
    the fingers, which a 70 mm opening does not clear."""
    turned = TOP_DOWN @ geometry.axis_angle([0.0, 0.0, 1.0], math.pi / 2)

    def change(t):
        for key in ("pre_grasp", "grasp", "post_grasp"):
            _set(t, f"grasp/{key}/orientation", quat_of(turned))

    report = _tray(examples, change)
    assert [d.code for d in report.diagnostics] == ["opening-width"]
    assert "120.0 mm across the fingers" in report.diagnostics[0].message


@pytest.mark.parametrize(
    ("low", "high", "fails"),
    [(10000.0, 40000.0, False), (40000.0, 40000.0, True), (50000.0, 40000.0, True)],
)
def test_pressure_range(examples, low, high, fails):
    report = _tray(examples, lambda t: _set(t, "grasp/pressure", {"min": low, "max": high}))
    expected = [("error", f"{GRASP}/pressure")] if fails else []
    assert _found(report, "pressure-range") == expected


@pytest.mark.parametrize(("high", "fails"), [(59000.0, False), (60000.0, False), (61000.0, True)])
def test_pressure_fragility(examples, high, fails):
    report = _tray(examples, lambda t: _set(t, "grasp/pressure/max", high))
    expected = [("error", f"{GRASP}/pressure/max")] if fails else []
    assert _found(report, "pressure-fragility") == expected


def test_no_fragility_warns(examples):
    report = _tray(examples, lambda t: t.pop("fragility"))
    assert _found(report, "no-fragility") == [("warning", f"{GRASP}/pressure")]
    assert report.valid
    path = _library(examples)
    assert not report_of(check(path, strict=True), path).valid


# -- place frames ---------------------------------------------------------------------------


def test_pre_place_axis(examples):
    report = _tray(examples, lambda t: _set(t, "place_on/stack_plate/pre_place/position/y", 0.004))
    assert _found(report, "pre-place-axis") == [("error", f"{PLATE}/pre_place/position")]
    report = _tray(examples, lambda t: _set(t, "place_on/stack_plate/pre_place/position/y", 0.001))
    assert _found(report, "pre-place-axis") == []


@pytest.mark.parametrize(("z", "fails"), [(0.03, False), (0.015, True), (0.5, True), (0.0, True)])
def test_pre_place_standoff(examples, z, fails):
    """The plate's place is 10 mm above the target; pre-place must be 10-300 mm above that."""
    report = _tray(examples, lambda t: _set(t, "place_on/stack_plate/pre_place/position/z", z))
    expected = [("error", f"{PLATE}/pre_place/position")] if fails else []
    assert _found(report, "pre-place-standoff") == expected


@pytest.mark.parametrize(("degrees", "fails"), [(1.0, False), (5.0, True)])
def test_pre_place_orientation(examples, degrees, fails):
    turned = quat_of(geometry.axis_angle([0.0, 0.0, 1.0], math.radians(degrees)))
    report = _tray(
        examples, lambda t: _set(t, "place_on/stack_plate/pre_place/orientation", turned)
    )
    expected = [("error", f"{PLATE}/pre_place/orientation")] if fails else []
    assert _found(report, "pre-place-orientation") == expected


@pytest.mark.parametrize(("z", "fails"), [(0.05, False), (0.01, True), (0.015, True)])
def test_post_place_retreat(examples, z, fails):
    report = _tray(examples, lambda t: _set(t, "place_on/stack_plate/post_place/position/z", z))
    expected = [("error", f"{PLATE}/post_place/position")] if fails else []
    assert _found(report, "post-place-retreat") == expected


@pytest.mark.parametrize(
    ("width", "words"), [(0.07, None), (0.05, "does not free"), (0.09, "exceeds the gripper")]
)
def test_release_width(examples, width, words):
    report = _tray(examples, lambda t: _set(t, "place_on/stack_plate/release_width", width))
    found = [d for d in report.diagnostics if d.code == "release-width"]
    if words is None:
        assert found == []
    else:
        assert [d.pointer for d in found] == [f"{PLATE}/release_width"]
        assert words in found[0].message


# -- overriding the bounds ------------------------------------------------------------------


def test_frame_rules_override_loosens_a_verdict(examples):
    change = lambda t: _set(t, "grasp/pre_grasp/position/x", 0.01)  # noqa: E731
    assert not _tray(examples, change).valid
    report = _tray(examples, change, rules={"axis_tolerance": 0.02})
    assert report.valid and report.diagnostics == []


def test_frame_rules_override_tightens_a_verdict(examples):
    report = _tray(examples, rules={"gripper_max_width": 0.06, "standoff_max": 0.05})
    found = {(d.code, d.pointer) for d in report.diagnostics}
    assert ("opening-width", f"{GRASP}/gripper/opening_width") in found
    assert ("pre-grasp-standoff", f"{GRASP}/pre_grasp/position") in found
    assert ("pre-place-standoff", f"{PLATE}/pre_place/position") in found
    assert not report.valid


@pytest.mark.parametrize(
    ("rules", "code"),
    [
        ({"standoff_min": 0.2}, "pre-grasp-standoff"),
        ({"orientation_tolerance": 1e-9}, None),
        ({"retreat_min": 0.2}, "post-grasp-retreat"),
        ({"width_clearance": 0.02}, "opening-width"),
    ],
)
def test_each_bound_is_honoured(examples, rules, code):
    report = _tray(examples, rules=rules)
    if code is None:  # the example's frames are exactly aligned: even a tiny tolerance holds
        assert report.valid
    else:
        assert code in {d.code for d in report.diagnostics}


def test_a_tasks_frame_rules_do_not_change_a_librarys_verdict(examples):
    """Rules belong to the file that defines the objects."""
    edit(_library(examples), lambda d: _set(d["objects"][0], "grasp/pre_grasp/position/x", 0.01))
    task = edit(
        examples / "wafer_tray_stacking.json",
        lambda d: d.update(frame_rules={"axis_tolerance": 0.05}),
    )
    reports = check(task)
    assert report_of(reports, task).valid
    assert not report_of(reports, _library(examples)).valid


def test_invalid_frame_rules_are_schema_errors(examples):
    report = _tray(examples, rules={"axis_tolerance": 0})
    assert [(d.code, d.pointer) for d in report.diagnostics] == [
        ("value", "/frame_rules/axis_tolerance")
    ]
