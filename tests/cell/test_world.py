"""The sim world's rules for released objects: rest on the support, fall when dropped."""

from __future__ import annotations

import numpy as np

from pbd import geometry
from pbd.cell.interfaces import Table
from pbd.cell.sim.world import FALL_HEIGHT, FLOOR_Z, PRESS_DEPTH, SimObject, SimWorld

TABLE = Table(1.0, 1.0, 0.5, 0.0)


def _box(name: str, x: float, y: float, z: float, size=(0.1, 0.06, 0.02)) -> SimObject:
    return SimObject(name, "box", size, geometry.transform(None, (x, y, z)))


def test_release_just_above_a_support_rests_on_it_without_a_fall() -> None:
    base = _box("base#1", 0.5, 0.0, 0.0)
    held = _box("held#2", 0.5, 0.0, 0.0205)
    world = SimWorld(TABLE, [base, held])
    release = world.release("held#2")
    assert release.resting_on == "base#1" and not release.fell
    assert held.pose[2, 3] == base.top_z()
    assert world.covered(base)


def test_release_from_height_is_a_fall_that_is_reported() -> None:
    held = _box("held#2", 0.5, 0.0, FALL_HEIGHT + 0.02)
    world = SimWorld(TABLE, [held])
    release = world.release("held#2")
    assert release.fell and release.resting_on == "table"
    assert np.isclose(release.drop_m, FALL_HEIGHT + 0.02)
    assert held.pose[2, 3] == 0.0


def test_release_off_the_table_falls_to_the_floor() -> None:
    held = _box("held#2", 1.5, 0.0, 0.05)
    world = SimWorld(TABLE, [held])
    release = world.release("held#2")
    assert release.fell and release.resting_on is None
    assert held.pose[2, 3] == FLOOR_Z


def test_tilted_release_topples() -> None:
    held = _box("held#2", 0.5, 0.0, 0.001)
    held.pose[:3, :3] = geometry.axis_angle((1, 0, 0), np.radians(10))
    world = SimWorld(TABLE, [held])
    assert world.release("held#2").fell


def test_an_object_let_go_a_little_inside_its_support_was_pressed_onto_it() -> None:
    """Solids do not pass through each other: 2 mm too low is on the plate, not under it."""
    base = _box("base#1", 0.5, 0.0, 0.0)
    held = _box("held#2", 0.5, 0.0, base.top_z() - 0.002)
    world = SimWorld(TABLE, [base, held])
    release = world.release("held#2")
    assert release.resting_on == "base#1" and not release.fell
    assert held.pose[2, 3] == base.top_z()
    assert np.isclose(release.drop_m, -0.002)


def test_an_object_brought_deeper_than_the_press_depth_is_not_on_that_support() -> None:
    base = _box("base#1", 0.5, 0.0, 0.0)
    held = _box("held#2", 0.5, 0.0, base.top_z() - PRESS_DEPTH - 0.002)
    world = SimWorld(TABLE, [base, held])
    assert world.release("held#2").resting_on == "table"
