"""Every example task certified at ``shop-floor``, on seeds that once failed.

A handful of trials per example keeps the suite fast; the full run (hundreds of trials
per example, and ``harsh``) is ``benchmarks/certify.py``'s robustness section. The seeds
are ones each example failed before its placements were fixed (the plate seen 2.8 mm
low and the tray put through it, parts aimed from the survey's distant sighting).
"""

from __future__ import annotations

import pytest

from pbd.certify.run import certify
from pbd.certify.trial import load_spec

from .helpers import EXAMPLES

ONCE_FAILED = {
    "wafer_tray_stacking.json": ("sim_panda.json", 12),  # seeds 12, 13
    "machine_tending.json": ("sim_panda.json", 3),  # seeds 3, 4
    "sort_parts.json": ("sim_sorting.json", 3),  # seeds 3, 4
}


@pytest.mark.parametrize("task", sorted(ONCE_FAILED))
def test_the_example_certifies_at_shop_floor(task: str) -> None:
    cell, first_seed = ONCE_FAILED[task]
    report = certify(
        EXAMPLES / task,
        EXAMPLES / "cells" / cell,
        load_spec("shop-floor"),
        trials=2,
        first_seed=first_seed,
        workers=2,
    )
    failed = {e.seed: e.message for e in report.entries if e.outcome != "success"}
    assert not failed, failed
    assert all(e <= 0.001 for entry in report.entries for e in entry.placement_error_m)
