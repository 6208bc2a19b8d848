"""The pydantic models: poses, quaternion tolerance, one-target rules, defaults."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from pbd import geometry
from pbd.dsl.files import ObjectLibrary, TaskFile
from pbd.dsl.geometry_types import QUATERNION_TOLERANCE, Pose, Quaternion
from pbd.dsl.objects import GraspParams, GripperSettings, ObjectType, PlaceParams
from pbd.dsl.rules import FrameRules
from pbd.dsl.steps import (
    Confirm,
    ForEach,
    Grasp,
    LookAt,
    Move,
    Perceive,
    Place,
    Retry,
    Tolerance,
)

from .helpers import EXAMPLES, IDENTITY, minimal_task, pose, read


def test_quaternion_within_tolerance_is_accepted():
    q = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0 + 5e-4)
    assert q.w == pytest.approx(1.0005)


@pytest.mark.parametrize("w", [1.1, 0.9, 0.0])
def test_quaternion_beyond_tolerance_is_rejected(w):
    with pytest.raises(ValidationError, match="unit length"):
        Quaternion(x=0.0, y=0.0, z=0.0, w=w)


def test_quaternion_with_a_huge_component_is_rejected_not_overflowed():
    # Found by the mutation test: squaring 1.3e154 overflowed instead of failing validation.
    with pytest.raises(ValidationError, match="unit length"):
        Quaternion(x=1.3407807929942597e154, y=0.0, z=0.0, w=0.0)


def test_quaternion_tolerance_is_the_documented_one():
    assert QUATERNION_TOLERANCE == 1e-3
    Quaternion(x=0.0, y=0.0, z=0.0, w=1.0 + 0.9e-3)
    with pytest.raises(ValidationError):
        Quaternion(x=0.0, y=0.0, z=0.0, w=1.0 + 1.1e-3)


def test_quaternion_needs_named_fields():
    with pytest.raises(ValidationError):
        Quaternion.model_validate([0.0, 0.0, 0.0, 1.0])
    with pytest.raises(ValidationError):
        Quaternion.model_validate({"x": 0, "y": 0, "z": 0})


def test_pose_matrix_round_trip():
    rotation = geometry.axis_angle([0.3, -0.2, 0.9], 1.1)
    matrix = geometry.transform(rotation, [0.4, -0.1, 0.25])
    p = Pose.from_matrix("base", matrix)
    assert p.frame == "base"
    assert np.allclose(p.matrix(), matrix, atol=1e-12)
    assert math.isclose(
        math.sqrt(sum(v * v for v in p.orientation.model_dump().values())), 1.0, abs_tol=1e-12
    )


@pytest.mark.parametrize("frame", ["world", "base", "tcp", "wafer_tray", "wafer_tray#3", "$tray"])
def test_pose_frames_accepted(frame):
    assert Pose.model_validate(pose(frame, (0, 0, 0))).frame == frame


@pytest.mark.parametrize("frame", ["", "3d", "tray#x", "$", "a b", "tray#3#4"])
def test_pose_frames_rejected(frame):
    with pytest.raises(ValidationError):
        Pose.model_validate(pose(frame, (0, 0, 0)))


def test_pose_requires_frame_and_fields():
    with pytest.raises(ValidationError):
        Pose.model_validate({"position": {"x": 0, "y": 0, "z": 0}, "orientation": IDENTITY})
    with pytest.raises(ValidationError):
        Pose.model_validate(pose("base", (0, 0, 0)) | {"extra": 1})


@pytest.mark.parametrize("bad", ["0.5", True, None, [0.5]])
def test_numbers_are_strict(bad):
    """The schema says number: strings and booleans are not silently converted."""
    with pytest.raises(ValidationError):
        Pose.model_validate(pose("base", (bad, 0, 0)))  # type: ignore[arg-type]


def test_integers_are_accepted_as_numbers():
    assert Pose.model_validate(pose("base", (1, 0, 0))).position.x == 1.0


MOVE_TARGETS = {
    "configuration": "home",
    "joints": [0.0, 0.1],
    "pose": pose("base", (0.4, 0.0, 0.3)),
    "to": "above",
}


@pytest.mark.parametrize("target", sorted(MOVE_TARGETS))
def test_move_takes_exactly_one_target(target):
    move = Move.model_validate({"type": "Move", target: MOVE_TARGETS[target]})
    assert getattr(move, target) is not None


@pytest.mark.parametrize(
    "targets", [(), ("configuration", "joints"), ("pose", "to"), tuple(MOVE_TARGETS)]
)
def test_move_rejects_none_or_several_targets(targets):
    data = {"type": "Move", **{t: MOVE_TARGETS[t] for t in targets}}
    with pytest.raises(ValidationError, match="exactly one target"):
        Move.model_validate(data)


def test_place_needs_exactly_one_of_on_and_at():
    assert Place.model_validate({"type": "Place", "object": "a", "on": "b"}).on == "b"
    assert Place.model_validate({"type": "Place", "object": "a", "at": "p"}).at == "p"
    for data in ({}, {"on": "b", "at": "p"}):
        with pytest.raises(ValidationError, match="exactly one of 'on'"):
            Place.model_validate({"type": "Place", "object": "a", **data})


def test_place_stack_applies_to_on_only():
    assert Place.model_validate({"type": "Place", "object": "a", "on": "b", "stack": True}).stack
    with pytest.raises(ValidationError, match="'stack' applies"):
        Place.model_validate({"type": "Place", "object": "a", "at": "p", "stack": True})


def test_lookat_needs_exactly_one_of_object_and_point():
    point = {"frame": "base", "position": {"x": 0.5, "y": 0, "z": 0}}
    assert LookAt.model_validate({"type": "LookAt", "object": "a"}).object == "a"
    assert LookAt.model_validate({"type": "LookAt", "point": point}).point is not None
    for data in ({}, {"object": "a", "point": point}):
        with pytest.raises(ValidationError, match="exactly one of 'object' or 'point'"):
            LookAt.model_validate({"type": "LookAt", **data})


def test_step_defaults():
    move = Move.model_validate({"type": "Move", "to": "p"})
    assert (move.speed, move.timeout, move.tolerance) == (1.0, 15.0, Tolerance())
    assert (Tolerance().position, Tolerance().orientation) == (0.0005, 0.005)
    grasp = Grasp.model_validate({"type": "Grasp", "object": "a"})
    assert (grasp.force, grasp.timeout) == (None, 30.0)
    place = Place.model_validate({"type": "Place", "object": "a", "on": "b"})
    assert (place.stack, place.timeout) == (False, 30.0)
    look = LookAt.model_validate({"type": "LookAt", "object": "a"})
    assert (look.distance, look.timeout) == (0.4, 10.0)
    perceive = Perceive.model_validate({"type": "Perceive"})
    assert (perceive.objects, perceive.require, perceive.min_count) == ([], "all", 1)
    assert (perceive.min_confidence, perceive.timeout) == (0.5, 2.0)
    assert Confirm.model_validate({"type": "Confirm", "message": "ok?"}).timeout is None
    wait = {"type": "Wait", "duration": 1.0}
    assert Retry.model_validate({"type": "Retry", "steps": [wait]}).count == 3
    each = ForEach.model_validate({"type": "ForEach", "object": "a", "as": "x", "steps": [wait]})
    assert (each.as_, each.order) == ("x", "tag_id")


@pytest.mark.parametrize(
    "step",
    [
        {"type": "Move", "to": "p", "speed": 0.0},
        {"type": "Move", "to": "p", "speed": 1.5},
        {"type": "Wait", "duration": -0.1},
        {"type": "Retry", "count": 0, "steps": [{"type": "Wait", "duration": 1}]},
        {"type": "Repeat", "steps": [{"type": "Wait", "duration": 1}]},
        {"type": "Sequence", "steps": []},
        {"type": "Fallback", "alternatives": []},
        {"type": "Perceive", "require": "most"},
        {"type": "Perceive", "min_confidence": 1.5},
        {"type": "ForEach", "object": "a#1", "as": "x", "steps": [{"type": "Wait", "duration": 1}]},
        {"type": "ForEach", "object": "a", "as": "$x", "steps": [{"type": "Wait", "duration": 1}]},
        {"type": "Confirm", "message": ""},
        {"type": "Include", "task": ""},
        {"type": "Grasp", "object": "a", "force": 0},
        {"type": "Teleport", "to": "p"},
    ],
)
def test_invalid_steps_are_rejected(step):
    with pytest.raises(ValidationError):
        TaskFile.model_validate(minimal_task(steps=[step]))


def test_nested_composites_parse():
    inner = {"type": "Fallback", "alternatives": [{"type": "Wait", "duration": 1}] * 2}
    task = TaskFile.model_validate(
        minimal_task(
            steps=[
                {
                    "type": "Repeat",
                    "count": 2,
                    "steps": [
                        {
                            "type": "Sequence",
                            "steps": [inner, {"type": "Include", "task": "x.json"}],
                        }
                    ],
                }
            ]
        )
    )
    assert task.steps[0].steps[0].steps[0].alternatives[1].duration == 1.0


def test_task_file_defaults_and_version():
    task = TaskFile.model_validate(minimal_task())
    assert (task.kind, task.description, task.objects, task.poses) == ("task", "", [], {})
    assert task.frame_rules == FrameRules()
    assert task.schema_ is None
    with pytest.raises(ValidationError):
        TaskFile.model_validate(minimal_task(schema_version=2))
    with pytest.raises(ValidationError):
        TaskFile.model_validate(minimal_task(steps=[]))


def test_frame_rules_defaults():
    rules = FrameRules()
    assert rules.model_dump() == {
        "standoff_min": 0.01,
        "standoff_max": 0.30,
        "axis_tolerance": 0.002,
        "orientation_tolerance": 0.035,
        "retreat_min": 0.01,
        "width_clearance": 0.002,
        "gripper_max_width": 0.08,
    }


def _tray() -> dict:
    return read(EXAMPLES / "objects" / "trays.json")["objects"][0]


def test_object_type_from_the_example_and_its_defaults():
    tray = ObjectType.model_validate(_tray())
    assert tray.instance_tag_ids == [1, 2, 3, 4, 5, 6]
    assert tray.tags[0].family == "tag36h11"
    assert isinstance(tray.grasp, GraspParams)
    assert set(tray.place_on) >= {"stack_plate", "table"}
    gripper = GripperSettings.model_validate({"opening_width": 0.07})
    assert (gripper.closing_speed, gripper.force) == (0.05, 20.0)
    place = PlaceParams.model_validate(
        {k: v for k, v in _tray()["place_on"]["table"].items() if k.endswith("place")}
    )
    assert (place.release_width, place.settle_time, place.tolerance) == (None, 0.2, 0.001)


def test_object_type_rejects_repeated_tag_ids():
    tray = _tray()
    tray["tags"][0]["ids"] = [1, 2, 1]
    with pytest.raises(ValidationError, match="listed twice"):
        ObjectType.model_validate(tray)


@pytest.mark.parametrize(
    ("where", "value"),
    [
        (("dimensions", "x"), 0.0),
        (("fragility", "max_contact_pressure"), -1.0),
        (("tags", 0, "size"), 0.0),
        (("tags", 0, "family"), "tag99h99"),
        (("tags", 0, "ids"), []),
        (("grasp", "gripper", "opening_width"), 0.0),
        (("grasp", "pressure", "min"), -1.0),
        (("grasp", "settle_time"), -0.1),
        (("name",), "has space"),
    ],
)
def test_object_type_field_bounds(where, value):
    tray = _tray()
    node = tray
    for key in where[:-1]:
        node = node[key]
    node[where[-1]] = value
    with pytest.raises(ValidationError):
        ObjectType.model_validate(tray)


def test_object_library_needs_objects():
    with pytest.raises(ValidationError):
        ObjectLibrary.model_validate({"schema_version": 1, "objects": []})
    lib = ObjectLibrary.model_validate({"schema_version": 1, "objects": [{"include": "x.json"}]})
    assert lib.objects[0].include == "x.json"
