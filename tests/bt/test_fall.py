"""A placement taught too high: the released tray falls, and the run says so."""

from __future__ import annotations

import re
from pathlib import Path

from .helpers import PANDA_CELL, STACKING, edit, object_type, run


def test_a_tray_released_above_its_support_falls_and_place_fails(examples: Path) -> None:
    def too_high(library: dict) -> None:
        place = object_type(library, "wafer_tray")["place_on"]["stack_plate"]
        place["place"]["position"]["z"] += 0.03  # still 50 mm below pre_place: frames valid

    edit(examples / "objects" / "trays.json", too_high)
    result = run(examples / STACKING, examples / PANDA_CELL)
    assert not result.report.success
    # 30 mm too high, give or take what perceiving the plate and the tray leaves (< 1 mm)
    assert re.search(r"fell when released: seen (29|30|31) mm below", result.report.failure)
    assert "(/steps/3/steps/0/steps/1): " in result.report.failure
    assert result.report.placements and result.report.placements[0]["fell"]
    assert result.kinds("step_retried"), "the Retry around Grasp+Place tried again"
