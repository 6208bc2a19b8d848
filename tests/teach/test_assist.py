"""Travel that respects people: the assistive keys teach a part from scratch in a few
presses, no press is dropped as a jump, and the screen gives the figures."""

from __future__ import annotations

import numpy as np
import pytest

from pbd.bt.engine import load_cell
from pbd.geometry import transform
from pbd.teach.dry_run import dry_run
from pbd.teach.guidance import ObstacleClearance, guidance
from pbd.teach.keyboard import SPEED_LEVELS, KeyboardSource
from pbd.teach.session import TeachSession
from pbd.teach.task_builder import write_task

from .helpers import ASSISTED_KEYS, DOWN, SURVEY, copy_examples, press_keys, sim_cell


def scratch(objects: dict, name: str = "wafer_tray") -> dict:
    """The types with ``name`` untaught (what ``--from-scratch`` does)."""
    return {**objects, name: objects[name].model_copy(update={"grasp": None, "place_on": {}})}


def settle(session, seconds: float) -> None:
    end = session.cell.clock.now() + seconds
    while session.cell.clock.now() < end:
        session.tick()


@pytest.fixture(scope="module")
def assisted(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("assisted")
    examples = copy_examples(tmp)
    library = examples / "objects" / "trays.json"
    cell, objects = sim_cell(examples)
    try:
        keyboard = KeyboardSource(cell.clock.now)
        session = TeachSession(cell, scratch(objects), keyboard, library=library)
        settle(session, 0.5)  # the first looks
        presses, robot_s = press_keys(session, keyboard, ASSISTED_KEYS)
    finally:
        cell.close()
    return examples, library, session, presses, robot_s


def test_one_part_is_taught_from_scratch_in_few_presses(assisted):
    _, _, session, presses, robot_s = assisted
    assert presses <= 30 and robot_s <= 90.0
    assert session.missing() == []
    kinds = [e.kind for e in session.events]
    assert "saved" in kinds and "refused" not in kinds and "jump_rejected" not in kinds
    grasp = session.keyframes["grasp"].relative
    assert grasp[2, 3] == pytest.approx(0.013, abs=0.002)  # half the tray's 26 mm


def test_the_task_it_demonstrates_runs(assisted):
    examples, library, session, _, _ = assisted
    path = examples / "assisted.json"
    task = write_task(path, "assisted", session.actions, library, session.sightings)
    assert [s["type"] for s in task.document["steps"]] == ["Move", "Perceive", "Grasp", "Place"]
    outcome = dry_run(path, examples / "cells" / "sim_panda.json")
    assert outcome.success, outcome.message


@pytest.fixture
def session(tmp_path):
    examples = copy_examples(tmp_path)
    cell, objects = sim_cell(examples)
    keyboard = KeyboardSource(cell.clock.now)
    yield TeachSession(cell, scratch(objects), keyboard), keyboard
    cell.close()


def test_no_press_is_taken_for_a_jump(session):
    """Five presses at the largest step in one tick: 250 mm, all of it travelled."""
    s, keyboard = session
    settle(s, 0.3)
    keyboard.handle_key(" ")
    settle(s, 0.2)
    keyboard.speed_level = len(SPEED_LEVELS) - 1
    start = s.cell.arm.tcp_pose()[:3, 3].copy()
    for _ in range(5):
        keyboard.handle_key("s")  # -x
    settle(s, 6.0)
    moved = start - s.cell.arm.tcp_pose()[:3, 3]
    assert moved[0] == pytest.approx(5 * SPEED_LEVELS[-1][0], abs=1e-3)
    assert "jump_rejected" not in [e.kind for e in s.events]


def test_an_assist_needs_the_clutch_and_a_part(session):
    s, keyboard = session
    settle(s, 0.3)
    keyboard.handle_key("b")
    settle(s, 0.05)
    refused = [e.message for e in s.events if e.kind == "refused"]
    assert refused and "engage the clutch" in refused[-1]


def test_the_target_key_again_goes_to_the_next_target(session):
    """With no place taught, every known object is a candidate: each press of t over a
    target goes on to the next one."""
    s, keyboard = session
    settle(s, 0.3)
    press_keys(s, keyboard, ASSISTED_KEYS[:1])
    # The operator surveys (the start pose sees two trays only), then jogs over tray 2.
    keyboard.go_to(s.teleop.input_for(SURVEY))
    settle(s, 6.0)
    press_keys(s, keyboard, [("p", "perceive")])
    above = s.cell.truth.pose("wafer_tray#2") @ transform(DOWN, (0.0, 0.0, 0.1))
    keyboard.go_to(s.teleop.input_for(above))
    settle(s, 6.0)
    press_keys(s, keyboard, ASSISTED_KEYS[2:7])  # down, grasp, close, up
    assert s.grip is not None and s.grip.instance_id == "wafer_tray#2"
    press_keys(s, keyboard, [("t", "arrived"), ("t", "arrived"), ("t", "arrived")])
    visited = [e.message.split()[1] for e in s.events if e.kind == "arrived"][-3:]
    assert len(set(visited)) == 3, visited


def test_the_screen_gives_the_parts_offset_and_the_fingertips_height(session):
    s, keyboard = session
    settle(s, 0.3)
    press_keys(s, keyboard, ASSISTED_KEYS[:2])  # over the part
    lines = guidance(s)
    tcp = s.cell.arm.tcp_pose()
    assert lines[0] == f"fingertips {tcp[2, 3] * 1000:.0f} mm above the table"
    part = lines[1]
    assert part.startswith("part wafer_tray#") and "dx" in part and "above its top" in part
    dx = float(part.split("dx ")[1].split()[0])
    assert abs(dx) < 2.0  # right over it
    est = s.object_in_view()
    truth = s.cell.truth.pose(est.instance_id)
    assert np.linalg.norm(truth[:2, 3] - tcp[:2, 3]) < 0.003


def test_the_screen_says_how_close_the_arm_is_to_the_nearest_obstacle(tmp_path):
    """The sorting cell's wall: far from the arm at the start, 0.1 m below the fingertips
    held over its top."""
    examples = copy_examples(tmp_path)
    cell, objects = sim_cell(examples, "sim_sorting_wall")
    try:
        cell_file = load_cell(examples / "cells" / "sim_sorting_wall.json")[0]
        clearance = ObstacleClearance.of_cell(cell_file, examples / "cells", cell.robot)
        assert clearance is not None
        keyboard = KeyboardSource(cell.clock.now)
        s = TeachSession(cell, objects, keyboard)
        settle(s, 0.3)
        [line] = [x for x in guidance(s, clearance) if x.startswith("nearest obstacle")]
        assert line.startswith("nearest obstacle: wall ")
        assert clearance(s)[0] > 0.2  # the arm at its start, far from it
        # Over the wall's top (0.2 m) with the fingertips 0.1 m above it.
        over = transform(DOWN, (0.45, 0.2, 0.3))
        press_keys(s, keyboard, ASSISTED_KEYS[:1])
        keyboard.go_to(s.teleop.input_for(over))
        settle(s, 5.0)
        distance, part, obstacle = clearance(s)
        assert obstacle == "wall" and 0.07 < distance < 0.105, (distance, part)
        assert "finger" in part or "hand" in part
    finally:
        cell.close()
    no_obstacles = load_cell(examples / "cells" / "sim_panda.json")[0]
    assert ObstacleClearance.of_cell(no_obstacles, examples / "cells", cell.robot) is None
