"""6D invariance: the taught grasps and placements hold wherever the objects are.

The stacking task runs on a cell whose trays and plate are moved and turned
on the table (kept reachable and inside the survey view): the same task file,
untouched, still stacks every tray on the plate to the millimetre.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from .helpers import PANDA_CELL, PLACEMENT_BAR_M, STACKING, Run, edit, put, run

LAYOUT = {
    ("wafer_tray", 1): (0.58, -0.14, -1.05),
    ("wafer_tray", 2): (0.32, -0.08, 1.25),
    ("wafer_tray", 3): (0.62, 0.14, 2.2),
    ("stack_plate", 20): (0.36, 0.2, 0.6),
}
"""(type, tag) -> (x, y, yaw): every object moved by centimetres and turned, some past 90 deg."""
FIXTURE_CLEAR = (0.75, -0.32, -0.3)
"""Where the inspection fixture goes in the moved layout: where it stands, a finger would
land on its corner at tray#1's grasp (the run refuses that approach; validate reports it,
tests/bt/test_clearance_check.py)."""


@pytest.fixture(scope="module")
def moved(examples: Path) -> Run:
    cell = examples / "cells" / "moved.json"
    cell.write_text((examples / PANDA_CELL).read_text())

    def rearrange(data: dict) -> None:
        data["name"] = "sim_panda_moved"
        for (type_name, tag), (x, y, yaw) in LAYOUT.items():
            put(data, type_name, tag, x, y, yaw)
        put(data, "inspection_fixture", 30, *FIXTURE_CLEAR)

    edit(cell, rearrange)
    return run(examples / STACKING, cell)


def test_moved_and_rotated_layout_still_succeeds(moved: Run) -> None:
    assert moved.report.success, moved.report.failure
    assert len(moved.report.placements) == 3
    for placement in moved.report.placements:
        assert placement["error_m"] <= PLACEMENT_BAR_M, placement
        assert placement["true_error_m"] <= PLACEMENT_BAR_M, placement


def test_the_stack_follows_the_plate(moved: Run) -> None:
    """The trays stand on the plate where it now is, turned with it."""
    world = moved.engine.cell.world
    plate = world.objects["stack_plate#20"]
    x, y, yaw = LAYOUT[("stack_plate", 20)]
    assert plate.pose[:2, 3] == pytest.approx([x, y], abs=1e-9)  # the plate itself never moved
    for tag in (1, 2, 3):
        tray = world.objects[f"wafer_tray#{tag}"]
        offset = tray.pose[:2, 3] - plate.pose[:2, 3]
        assert float(np.linalg.norm(offset)) <= PLACEMENT_BAR_M
        tray_yaw = math.atan2(tray.pose[1, 0], tray.pose[0, 0])
        turn = (tray_yaw - yaw + math.pi) % (2 * math.pi) - math.pi
        assert abs(turn) <= math.radians(1.0)
