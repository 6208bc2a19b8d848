"""The run-time clearance inputs: obstacles and the held object from the scene memory.

A memory fed detections of the shipped trays and plate, as Perceive feeds it,
then told a tray is held, as Grasp tells it; the goals a Place would command
are checked against what the memory believes, the way a primitive checks
them before it commands one.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pbd import geometry
from pbd.bt.clearance_guard import ClearanceGuard, held_in_hand, scene_obstacles
from pbd.cell.clearance import FRANKA_HAND, TABLE, Obstacle, Query, closed_width
from pbd.dsl.workspace import Workspace
from pbd.perception.scene_memory import ObjectObservation, SceneMemory

from .helpers import EXAMPLES

FLIP = geometry.transform(geometry.axis_angle((1, 0, 0), math.pi))
TABLE_TOP = Obstacle.table(1.2, 1.0, 0.45, 0.0)


def _objects():
    ws = Workspace()
    return {n: d.type for n, d in ws.objects_of(ws.load(EXAMPLES / "objects/trays.json")).items()}


def _memory_holding_tray_1(world_T_tcp: np.ndarray) -> SceneMemory:
    memory = SceneMemory(confirmations=1)
    seen = [
        ("wafer_tray#1", "wafer_tray", geometry.transform(None, (0.52, -0.08, 0.0))),
        ("wafer_tray#2", "wafer_tray", geometry.transform(None, (0.36, -0.16, 0.0))),
        ("stack_plate#20", "stack_plate", geometry.transform(None, (0.4, 0.18, 0.0))),
    ]
    memory.update([ObjectObservation(i, t, p, 0.0) for i, t, p in seen], 0.0)
    tray = memory.get("wafer_tray#1").pose
    memory.attach("wafer_tray#1", geometry.invert(world_T_tcp) @ tray)
    return memory


def test_obstacles_are_the_table_and_what_is_not_in_the_hand() -> None:
    grasp = geometry.transform(None, (0.52, -0.08, 0.0125)) @ FLIP
    memory = _memory_holding_tray_1(grasp)
    obstacles = scene_obstacles(TABLE_TOP, memory.instances(), _objects())
    assert [o.name for o in obstacles] == [TABLE, "stack_plate#20", "wafer_tray#2"]
    plate = obstacles[1].box
    assert plate.size == (0.22, 0.1, 0.01) and plate.pose[2, 3] == 0.005  # centred on its box


def test_a_place_goal_under_the_table_is_caught_before_it_is_commanded() -> None:
    grasp = geometry.transform(None, (0.52, -0.08, 0.0125)) @ FLIP
    memory = _memory_holding_tray_1(grasp)
    objects = _objects()
    held = held_in_hand(memory.get("wafer_tray#1"), objects["wafer_tray"], grasp)
    assert np.allclose(
        held.tcp_T_object, geometry.invert(geometry.transform(None, (0, 0, 0.0125)) @ FLIP)
    )
    width = closed_width(held.size, held.tcp_T_object)
    query = Query(scene_obstacles(TABLE_TOP, memory.instances(), objects), held=held, support=TABLE)
    now = geometry.transform(None, (0.34, 0.02, 0.0925)) @ FLIP  # pre-place over the slot
    good = geometry.transform(None, (0.34, 0.02, 0.0125)) @ FLIP
    sunk = geometry.transform(None, (0.34, 0.02, 0.0125 - 0.05)) @ FLIP
    assert not query.swept(now, good, width).collides
    c = query.swept(now, sunk, width)
    assert c.collides and c.describe() == "wafer_tray#1 would be 50.0 mm inside the table"
    on_plate = geometry.transform(None, (0.4, 0.18, 0.0125)) @ FLIP
    c = query.swept(now, on_plate, width)
    assert c.collides and c.obstacle == "stack_plate#20" and abs(c.min_m + 0.01) < 1e-9


def test_the_guard_built_from_the_cell_file_checks_a_goal_from_where_the_arm_is() -> None:
    ws = Workspace()
    cell_lf = ws.load(EXAMPLES / "cells/sim_panda.json")
    objects = _objects()
    guard = ClearanceGuard.from_cell(cell_lf.model, objects)
    assert guard.gripper == FRANKA_HAND and guard.table.box.size == (1.2, 1.0, 1.0)
    grasp = geometry.transform(None, (0.52, -0.08, 0.0125)) @ FLIP
    memory = _memory_holding_tray_1(grasp)
    held = held_in_hand(memory.get("wafer_tray#1"), objects["wafer_tray"], grasp)
    now = geometry.transform(None, (0.34, 0.02, 0.0925)) @ FLIP
    sunk = geometry.transform(None, (0.34, 0.02, 0.0125 - 0.05)) @ FLIP
    c = guard.check(memory.instances(), now, sunk, 0.06, held=held, support=TABLE)
    assert c.collides and c.part == "wafer_tray#1" and c.obstacle == TABLE
    assert c.at == 1.0 and c.min_m == pytest.approx(-0.05)  # deepest at the goal
    released = Obstacle.object("wafer_tray#1", held.size, geometry.transform(None, (0.34, 0.02, 0)))
    place = geometry.transform(None, (0.34, 0.02, 0.0125)) @ FLIP
    retreat = guard.check(
        memory.instances(), place, now, 0.07, grasping="wafer_tray#1", extra=[released]
    )
    assert not retreat.collides
    assert guard.check(memory.instances(), place, now, 0.05, extra=[released]).collides
