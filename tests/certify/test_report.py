"""The report's statistics and the trial draws, without running a trial."""

from __future__ import annotations

import numpy as np
import pytest

from pbd.bt.engine import load_cell
from pbd.certify.report import distribution, wilson_interval
from pbd.certify.sample import draw_trial
from pbd.dsl.perturbation import PRESETS, PerturbationFile

from .helpers import EXAMPLES


@pytest.mark.parametrize(
    "k, n, low, high",
    [
        (0, 10, 0.0, 0.2775),
        (10, 10, 0.7225, 1.0),
        (5, 10, 0.2366, 0.7634),
        (95, 100, 0.8882, 0.9785),
    ],
)
def test_wilson_interval_matches_the_published_values(k, n, low, high):
    lo, hi = wilson_interval(k, n)
    assert lo == pytest.approx(low, abs=1e-4) and hi == pytest.approx(high, abs=1e-4)


def test_distribution_ignores_unseen_placements():
    d = distribution([0.001, float("nan"), 0.003, 0.002])
    assert (d.count, d.median, d.worst) == (3, 0.002, 0.003)
    assert distribution([]).median is None


@pytest.fixture(scope="module")
def cell():
    return load_cell(EXAMPLES / "cells" / "sim_panda.json")[0]


def test_nominal_draws_nothing_but_the_seed(cell):
    draw = draw_trial(PRESETS["nominal"], cell, 7)
    assert draw.magnitude == 0.0 and draw.cell.sim.seed == 7
    assert draw.cell.scene == cell.scene
    assert np.array_equal(draw.perturbation.base_error, np.eye(4))
    assert draw.perturbation.gripper_force_scale == 1.0


def test_a_seed_draws_the_same_trial_and_other_seeds_differ(cell):
    spec = PRESETS["harsh"]
    a, b, c = draw_trial(spec, cell, 3), draw_trial(spec, cell, 3), draw_trial(spec, cell, 4)
    assert a.cell == b.cell and a.draws == b.draws and a.magnitude == b.magnitude
    assert np.array_equal(a.perturbation.camera_mount_error, b.perturbation.camera_mount_error)
    assert a.draws != c.draws


def test_a_knob_switched_off_leaves_the_others_draws_alone(cell):
    harsh = PRESETS["harsh"]
    calm_gripper = harsh.model_copy(update={"gripper": PRESETS["nominal"].gripper})
    a, b = draw_trial(harsh, cell, 11), draw_trial(calm_gripper, cell, 11)
    assert b.perturbation.gripper_force_scale == 1.0 != a.perturbation.gripper_force_scale
    assert a.cell.scene == b.cell.scene
    assert np.array_equal(a.perturbation.base_error, b.perturbation.base_error)


def test_object_offsets_follow_the_spread(cell):
    spec = PerturbationFile.model_validate(
        {"schema_version": 1, "name": "pos", "objects": {"position_m": {"scale": 0.01}}}
    )
    offsets = []
    for seed in range(200):
        draw = draw_trial(spec, cell, seed)
        for before, after in zip(cell.scene.instances, draw.cell.scene.instances, strict=True):
            offsets.append(after.pose.position.x - before.pose.position.x)
    offsets = np.array(offsets)
    assert abs(offsets.mean()) < 0.002 and 0.008 < offsets.std() < 0.012
    assert np.abs(offsets).max() <= 0.03 + 1e-12  # cut at 3 std


def test_successes_the_truth_puts_beyond_the_tolerance_are_counted_and_explained():
    """Judged on what the camera saw: a success can have a sim-truth error over the
    tolerance; the report says how many and why they still count."""
    from pbd.certify.html import render_html
    from pbd.certify.report import build_report, summary
    from pbd.dsl.certification import Execution, TrialEntry

    def entry(seed: int, outcome: str, beyond: int) -> TrialEntry:
        return TrialEntry(seed=seed, outcome=outcome, cycle_time_s=10.0, magnitude=0.5,
                          placement_error_m=[0.004], true_placement_error_m=[0.012],
                          truth_beyond_tolerance=beyond)  # fmt: skip

    entries = [entry(0, "success", 1), entry(1, "success", 0), entry(2, "failure", 1),
               entry(3, "success", 2)]  # fmt: skip
    execution = Execution(backend="pool", workers=1, wall_time_s=1.0, trials_per_minute=60.0)
    report = build_report("t.json", "c.json", PRESETS["nominal"], "nominal", entries, execution)
    assert report.successes == 3 and report.successes_truth_beyond_tolerance == 2
    text = summary(report)
    assert "2 of 3 successes (67%) placed a part the camera saw within its tolerance" in text
    assert "judged on what the camera sees" in text
    assert "judged on what the camera sees" in render_html(report)
    only_clean = [entry(0, "success", 0)]
    clean = build_report("t.json", "c.json", PRESETS["nominal"], "nominal", only_clean, execution)
    assert "judged on" not in summary(clean)
