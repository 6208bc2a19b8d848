"""``pbd validate --cell`` rejects frames that drive the gripper or its load through things.

The two cases of issue 12 (a Place 5 cm below the table top, a Place on a
"free spot" inside the stack plate's footprint) and a grasp whose approach
starts inside a neighbouring object, each derived from the shipped examples;
the examples themselves (and the moved layout the engine tests run) stay clean.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from pbd.bt.clearance_guard import gripper_geometry
from pbd.cell.clearance import FRANKA_HAND
from pbd.cli import app
from pbd.dsl.cell import GripperSpec

from .helpers import PANDA_CELL, SORTING, SORTING_CELL, STACKING, TENDING, edit, instance, put
from .test_invariance import FIXTURE_CLEAR, LAYOUT

UNLOAD = "/steps/8"
"""The machine-tending Place ``at`` the output slot."""
STACK_GRASP = "/steps/3/steps/0/steps/0"
STACK_PLACE = "/steps/3/steps/0/steps/1"


def _validate(task: Path, cell: Path) -> tuple[int, list[dict]]:
    result = CliRunner().invoke(
        app, ["validate", str(task), "--cell", str(cell), "--format", "json"]
    )
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    files = json.loads(result.stdout)["files"]
    return result.exit_code, [d for f in files for d in f["diagnostics"]]


def _collisions(diagnostics: list[dict]) -> list[dict]:
    return [d for d in diagnostics if d["code"] == "collision"]


def _task_copy(examples: Path, name: str, source: str, change) -> Path:
    path = examples / f"{name}.json"
    shutil.copyfile(examples / source, path)
    return edit(path, change)


def _cell_copy(examples: Path, name: str, change) -> Path:
    path = examples / "cells" / f"{name}.json"
    shutil.copyfile(examples / PANDA_CELL, path)
    return edit(path, change)


def _output_slot_at(x: float, y: float, z: float):
    def change(task: dict) -> None:
        task["poses"]["output_slot"]["position"] = {"x": x, "y": y, "z": z}

    return change


# -- the examples stay clean ------------------------------------------------------------------


@pytest.mark.parametrize(
    ("task", "cell"), [(STACKING, PANDA_CELL), (TENDING, PANDA_CELL), (SORTING, SORTING_CELL)]
)
def test_the_examples_are_clear_on_their_cells(examples: Path, task: str, cell: str) -> None:
    code, diagnostics = _validate(examples / task, examples / cell)
    assert code == 0, diagnostics
    assert not _collisions(diagnostics)


def _moved(fixture_at: tuple[float, float, float] | None):
    def rearrange(cell: dict) -> None:
        for (type_name, tag), (x, y, yaw) in LAYOUT.items():
            put(cell, type_name, tag, x, y, yaw)
        if fixture_at is not None:
            put(cell, "inspection_fixture", 30, *fixture_at)

    return rearrange


def test_the_moved_and_turned_layout_is_clear_with_the_fixture_out_of_the_way(
    examples: Path,
) -> None:
    cell = _cell_copy(examples, "moved_clear", _moved(FIXTURE_CLEAR))
    code, diagnostics = _validate(examples / STACKING, cell)
    assert code == 0, diagnostics


def test_the_engine_tests_moved_layout_lands_a_finger_on_the_fixture(examples: Path) -> None:
    """tray#1 lies so close to the inspection fixture that a Franka finger hits its corner."""
    code, diagnostics = _validate(examples / STACKING, _cell_copy(examples, "moved", _moved(None)))
    assert code == 1
    [hit] = _collisions(diagnostics)
    assert hit["pointer"] == f"{STACK_GRASP}/object"
    assert hit["message"] == (
        "grasp of wafer_tray#1: the gripper would be 16.4 mm inside inspection_fixture#30"
    )


# -- issue 12's two places ------------------------------------------------------------------


def test_a_place_below_the_table_top_is_a_located_collision(examples: Path) -> None:
    task = _task_copy(examples, "sunk_slot", TENDING, _output_slot_at(0.34, 0.02, -0.05))
    code, diagnostics = _validate(task, examples / PANDA_CELL)
    assert code == 1
    [hit] = _collisions(diagnostics)
    assert hit["pointer"] == f"{UNLOAD}/at" and hit["line"] > 1
    assert hit["message"] == (
        "place of wafer_tray#1 at 'output_slot': wafer_tray#1 would be 50.0 mm inside the table"
    )


def test_a_place_inside_the_plates_footprint_is_a_located_collision(examples: Path) -> None:
    cell = json.loads((examples / PANDA_CELL).read_text())
    plate = instance(cell, "stack_plate", 20)["pose"]["position"]
    free_spot = _output_slot_at(plate["x"] + 0.03, plate["y"], 0.0)  # looks free on the table
    task = _task_copy(examples, "on_plate_spot", TENDING, free_spot)
    code, diagnostics = _validate(task, examples / PANDA_CELL)
    assert code == 1
    [hit] = _collisions(diagnostics)
    assert hit["pointer"] == f"{UNLOAD}/at"
    assert "wafer_tray#1 would be 10.0 mm inside stack_plate#20" in hit["message"]


def test_a_place_just_above_its_support_is_clear(examples: Path) -> None:
    task = _task_copy(examples, "raised_slot", TENDING, _output_slot_at(0.34, 0.02, 0.004))
    code, diagnostics = _validate(task, examples / PANDA_CELL)
    assert code == 0, diagnostics


# -- grasps, stacks and moves -----------------------------------------------------------------

SHELF = {
    "name": "shelf",
    "description": "A machine's overhanging shelf.",
    "dimensions": {"x": 0.1, "y": 0.1, "z": 0.02},
    "tags": [
        {
            "family": "tag36h11",
            "size": 0.04,
            "ids": [40],
            "pose": {
                "frame": "object",
                "position": {"x": 0.0, "y": 0.0, "z": 0.02},
                "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
            },
        }
    ],
}


def _with_shelf(x: float, y: float, z: float):
    def change(cell: dict) -> None:
        cell["objects"].append(SHELF)
        cell["scene"]["instances"].append(
            {
                "type": "shelf",
                "tag_id": 40,
                "pose": {
                    "frame": "world",
                    "position": {"x": x, "y": y, "z": z},
                    "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
                },
            }
        )

    return change


def test_a_pre_grasp_inside_a_neighbouring_object_is_rejected(examples: Path) -> None:
    data = json.loads((examples / PANDA_CELL).read_text())
    tray = instance(data, "wafer_tray", 1)["pose"]["position"]
    cell = _cell_copy(examples, "shelf_over_tray", _with_shelf(tray["x"], tray["y"], 0.1))
    code, diagnostics = _validate(examples / STACKING, cell)
    assert code == 1
    hits = _collisions(diagnostics)
    assert [h["pointer"] for h in hits] == [f"{STACK_GRASP}/object"], hits
    assert hits[0]["message"].startswith("pre-grasp of wafer_tray#1: the gripper would be")
    assert hits[0]["message"].endswith("mm inside shelf#40")


def test_every_stack_level_is_checked(examples: Path) -> None:
    """A shelf over the plate leaves room for two trays' approach, not the third's."""
    data = json.loads((examples / PANDA_CELL).read_text())
    plate = instance(data, "stack_plate", 20)["pose"]["position"]
    cell = _cell_copy(examples, "shelf_over_plate", _with_shelf(plate["x"], plate["y"], 0.25))
    code, diagnostics = _validate(examples / STACKING, cell)
    assert code == 1
    hits = _collisions(diagnostics)
    assert hits and {h["pointer"] for h in hits} == {f"{STACK_PLACE}/on"}
    assert all("on stack_plate#20 (stack level 3)" in h["message"] for h in hits), hits
    assert all(h["message"].endswith("mm inside shelf#40") for h in hits), hits


def test_a_move_that_drags_the_held_object_through_the_table_is_rejected(examples: Path) -> None:
    def low_move(task: dict) -> None:
        task["poses"]["low"] = {
            "frame": "world",
            "position": {"x": 0.34, "y": 0.02, "z": 0.005},
            "orientation": {"x": 1.0, "y": 0.0, "z": 0.0, "w": 0.0},
        }
        task["steps"].insert(8, {"type": "Move", "to": "low"})

    task = _task_copy(examples, "low_move", TENDING, low_move)
    code, diagnostics = _validate(task, examples / PANDA_CELL)
    assert code == 1
    [hit] = _collisions(diagnostics)
    assert hit["pointer"] == "/steps/8/to"
    assert hit["message"] == (
        "move to 'low' holding wafer_tray#1: wafer_tray#1 would be 7.5 mm inside the table"
    )


def test_the_same_move_with_an_empty_hand_is_clear(examples: Path) -> None:
    def low_move(task: dict) -> None:
        task["poses"]["low"] = {
            "frame": "world",
            "position": {"x": 0.34, "y": 0.02, "z": 0.02},
            "orientation": {"x": 1.0, "y": 0.0, "z": 0.0, "w": 0.0},
        }
        task["steps"].insert(1, {"type": "Move", "to": "low"})  # before the first grasp

    code, diagnostics = _validate(_task_copy(examples, "low_empty", TENDING, low_move),
                                  examples / PANDA_CELL)  # fmt: skip
    assert code == 0, diagnostics


# -- the gripper's shape from the cell file ------------------------------------------------------


def test_the_cell_files_default_geometry_is_the_franka_hand() -> None:
    spec = GripperSpec.model_validate({"geometry": {}})
    assert gripper_geometry(spec) == FRANKA_HAND
    assert gripper_geometry(GripperSpec()) == FRANKA_HAND


def test_longer_fingers_from_the_cell_file_reach_the_table(examples: Path) -> None:
    """Fingers 20 mm past the TCP cannot grasp a 25 mm tray at its mid-height."""

    def long_fingers(cell: dict) -> None:
        cell["gripper"]["geometry"] = {"finger_tip": 0.02}

    cell = _cell_copy(examples, "long_fingers", long_fingers)
    code, diagnostics = _validate(examples / STACKING, cell)
    assert code == 1
    hits = _collisions(diagnostics)
    assert hits and {h["pointer"] for h in hits} >= {f"{STACK_GRASP}/object"}
    grasps = [h["message"] for h in hits if h["pointer"] == f"{STACK_GRASP}/object"]
    assert all(m.endswith("the gripper would be 7.5 mm inside the table") for m in grasps)
    assert len(grasps) == 3  # one per tray


# -- where the errors go ---------------------------------------------------------------------------


def test_each_fallback_alternative_is_located_on_its_own(examples: Path) -> None:
    """Machine tending grasps tray#1 in both alternatives of a Fallback, and later unloads it."""
    data = json.loads((examples / PANDA_CELL).read_text())
    tray = instance(data, "wafer_tray", 1)["pose"]["position"]
    cell = _cell_copy(examples, "shelf_over_tending", _with_shelf(tray["x"], tray["y"], 0.1))
    code, diagnostics = _validate(examples / TENDING, cell)
    assert code == 1
    pointers = sorted(h["pointer"] for h in _collisions(diagnostics))
    assert pointers == [
        "/steps/3/alternatives/0/object",
        "/steps/3/alternatives/1/steps/2/object",
        "/steps/7/object",
    ]


def test_a_collision_is_one_located_text_line_and_exit_1(examples: Path) -> None:
    task = _task_copy(examples, "sunk_text", TENDING, _output_slot_at(0.34, 0.02, -0.05))
    result = CliRunner().invoke(app, ["validate", str(task), "--cell", str(examples / PANDA_CELL)])
    assert result.exit_code == 1
    [line] = [x for x in result.stdout.splitlines() if "[collision]" in x]
    assert line.startswith(f"{task}:") and line.endswith(f"(at {UNLOAD}/at)")
    assert ": error[collision]: place of wafer_tray#1 at 'output_slot': " in line
