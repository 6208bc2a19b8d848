"""Outcomes decided by what the cell senses, and the safety limits on every run goal.

A placed object that vanishes (the camera cannot find it), one that lands where
it was not meant to go, and a Move below the table top: each fails its step with
a message that says what the cell saw, and the arm never crosses the table plane.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from pbd.cell.sim.world import FLOOR_Z

from .helpers import PANDA_CELL, STACKING, TENDING, edit, instance, start


def _variant(examples: Path, name: str, change) -> Path:
    """A copy of the stacking task beside it (its includes resolve), edited."""
    path = examples / f"{name}.json"
    path.write_text((examples / STACKING).read_text())
    return edit(path, change)


def _one_tray(task: dict) -> None:
    """Keep the stacking task to its first tray: survey, grasp, place."""
    for_each = task["steps"][3]
    for_each["steps"][0]["count"] = 1  # no retry: the first failure is the run's
    task["steps"] = task["steps"][:4]


def test_a_placed_object_that_vanishes_is_missing(examples: Path) -> None:
    task = _variant(examples, "vanish", _one_tray)
    engine, _ = start(task, examples / PANDA_CELL)
    truth = engine.cell.truth

    def vanish(release) -> None:  # the simulator drops it off the table: nothing to see
        obj = engine.cell.world.objects[release.instance_id]
        obj.pose = obj.pose.copy()
        obj.pose[2, 3] = FLOOR_Z

    truth.on_release = vanish
    try:
        report = engine.run()
    finally:
        engine.close()
    assert not report.success
    assert "is missing after the release: not seen where it was placed" in report.failure
    assert report.placements[0]["fell"]


def test_a_placement_seen_off_target_fails_with_the_seen_error(examples: Path) -> None:
    task = _variant(examples, "nudge", _one_tray)
    engine, _ = start(task, examples / PANDA_CELL)

    def nudge(release) -> None:  # it slid 4 mm after the release
        obj = engine.cell.world.objects[release.instance_id]
        obj.pose = obj.pose.copy()
        obj.pose[0, 3] += 0.004

    engine.cell.truth.on_release = nudge
    try:
        report = engine.run()
    finally:
        engine.close()
    assert not report.success
    assert "came to rest" in report.failure and "from where it was meant to go" in report.failure
    seen, true = report.placements[0]["error_m"], report.placements[0]["true_error_m"]
    assert 0.003 < seen < 0.005 and abs(seen - true) < 0.0005  # the camera saw the slide


def test_a_move_below_the_table_is_refused_before_the_arm_moves(examples: Path) -> None:
    def below_table(task: dict) -> None:
        task["poses"]["survey"]["position"]["z"] = -0.05
        task["steps"] = task["steps"][:2]

    task = _variant(examples, "below", below_table)
    engine, _ = start(task, examples / PANDA_CELL)
    lowest: list[float] = []
    engine.cell.on_step = lambda c: lowest.append(c.arm.tcp_pose()[2, 3])
    try:
        report = engine.run()
    finally:
        engine.close()
    assert not report.success
    assert report.failure.startswith("step rise to the survey pose (/steps/1)")
    # the clearance rule sees the fingers in the table before the workspace box does
    assert "mm inside the table; the arm did not move there" in report.failure
    assert min(lowest) > 0.0


def test_run_goals_keep_the_tcp_speed_limit(examples: Path) -> None:
    task = _variant(examples, "rise", lambda t: t.update(steps=t["steps"][:2]))
    engine, _ = start(task, examples / PANDA_CELL)
    cell = engine.cell
    positions: list[np.ndarray] = []
    cell.on_step = lambda c: positions.append(c.arm.tcp_pose()[:3, 3].copy())
    try:
        report = engine.run()
    finally:
        engine.close()
    assert report.success
    speeds = np.linalg.norm(np.diff(positions, axis=0), axis=1) / cell.clock.period
    assert speeds.max() > 0.1  # it did move fast somewhere (the test is not vacuous)
    assert speeds.max() <= cell.safety.max_linear_speed * 1.01


def _tending_unloading_at(examples: Path, name: str, x: float, y: float, z: float) -> Path:
    """Machine tending with its output slot moved (validate --cell refuses it; run anyway)."""
    path = examples / f"{name}.json"
    path.write_text((examples / TENDING).read_text())
    return edit(path, lambda t: t["poses"]["output_slot"].update(position={"x": x, "y": y, "z": z}))


def _run_watching_contact(task: Path, cell: Path) -> tuple[object, np.ndarray]:
    """Run to the end; where the held tray's bottom centre was, every control step."""
    engine, _ = start(task, cell, auto_confirm=True)
    bottoms: list[np.ndarray] = []

    def watch(c) -> None:
        held = c.world.held()
        if held is not None:
            bottoms.append(held.pose[:3, 3].copy())

    engine.cell.on_step = watch
    try:
        report = engine.run()
    finally:
        engine.close()
    return report, np.array(bottoms)


def test_a_place_below_the_table_fails_at_run_time_without_contact(examples: Path) -> None:
    task = _tending_unloading_at(examples, "sunk", 0.34, 0.02, -0.05)
    report, bottoms = _run_watching_contact(task, examples / PANDA_CELL)
    assert not report.success
    assert "(/steps/8): " in report.failure
    assert "outside the cell's workspace box" in report.failure or "inside the table" in (
        report.failure
    )
    assert bottoms[:, 2].min() >= -1e-3  # the tray never went into the table


def test_a_place_inside_the_plates_footprint_fails_at_run_time_without_contact(
    examples: Path,
) -> None:
    cell = json.loads((examples / PANDA_CELL).read_text())
    plate = instance(cell, "stack_plate", 20)["pose"]["position"]
    task = _tending_unloading_at(examples, "on_plate", plate["x"] + 0.03, plate["y"], 0.0)
    report, bottoms = _run_watching_contact(task, examples / PANDA_CELL)
    assert not report.success
    assert "(/steps/8): " in report.failure
    # 10 mm deep at the plate's perceived pose (the scene memory's, not the cell file's)
    assert re.search(r"would be 1\d\.\d mm inside stack_plate#20", report.failure)
    assert "the arm did not move there" in report.failure
    over_plate = (np.abs(bottoms[:, 0] - plate["x"]) < 0.11) & (
        np.abs(bottoms[:, 1] - plate["y"]) < 0.05
    )
    plate_top = 0.01
    assert np.all(bottoms[over_plate, 2] >= plate_top - 1e-3)  # never pushed into the plate


def _trays_retried(task: dict) -> None:
    """The stacking task to its trays, with its Retry x2 around [Grasp, Place]."""
    task["steps"] = task["steps"][:4]


def _run_moving_on_release(
    examples: Path, name: str, change, offset, *, times: int | None = None
) -> tuple[object, list, list[str]]:
    """Run a variant of the stacking task; the simulator moves each released object by
    ``offset`` (world, m), the first ``times`` releases only when given. (report, events,
    the instances moved)."""
    task = _variant(examples, name, change)
    engine, events = start(task, examples / PANDA_CELL)
    moved: list[str] = []

    def move(release) -> None:
        if times is None or len(moved) < times:
            moved.append(release.instance_id)
            obj = engine.cell.world.objects[release.instance_id]
            obj.pose = obj.pose.copy()
            obj.pose[:3, 3] += offset

    engine.cell.truth.on_release = move
    try:
        report = engine.run()
    finally:
        engine.close()
    return report, events, moved


def test_a_placement_seen_high_by_the_calibration_is_judged_across_its_support(
    examples: Path,
) -> None:
    """The camera's height of a placed object is as good as the arm's calibration; resting
    on its support, the tray is judged by where it lies across the plate."""
    report, _, _ = _run_moving_on_release(  # seen 3 mm high, 0.2 mm across
        examples, "high", _one_tray, (0.0002, 0.0, 0.003)
    )
    assert report.success, report.failure
    assert report.placements[0]["error_m"] < 0.001


def test_a_placed_object_seen_well_above_its_support_rests_on_something_else(
    examples: Path,
) -> None:
    report, _, _ = _run_moving_on_release(examples, "perched", _one_tray, (0.0, 0.0, 0.015))
    assert not report.success
    assert "rests on something else: seen 15 mm above where it was meant to rest" in (
        report.failure
    )


def test_a_retry_after_a_place_off_target_grasps_the_tray_where_it_lies(examples: Path) -> None:
    """Put down 4 mm off: the retried Grasp takes the tray from where the camera saw it
    come to rest, and the retried Place puts it right."""
    report, events, slid = _run_moving_on_release(
        examples, "again", _trays_retried, (0.004, 0.0, 0.0), times=1
    )
    assert report.success, report.failure
    first = [p for p in report.placements if p["object"] == slid[0]]
    assert [p["error_m"] > 0.003 for p in first] == [True, False]
    assert first[1]["true_error_m"] < 0.001
    assert [e.kind for e in events if e.kind == "step_retried"] == ["step_retried"]


def test_a_retry_after_a_place_failed_in_the_hand_does_not_grasp_again(
    examples: Path, monkeypatch
) -> None:
    """The Place fails with the tray still held: the retried Grasp finds its work done
    (it says so in the report) and the retried Place puts the tray down."""
    from pbd.bt.primitives import place
    from pbd.bt.primitives.base import StepFailure

    plan, calls = place.PlaceBehaviour.plan, []

    def fail_first(self):
        calls.append(self.pointer)
        if len(calls) == 1:
            raise StepFailure("the cell refused the first approach")
        return plan(self)

    monkeypatch.setattr(place.PlaceBehaviour, "plan", fail_first)
    task = _variant(examples, "held", _trays_retried)
    engine, _ = start(task, examples / PANDA_CELL)
    try:
        report = engine.run()
    finally:
        engine.close()
    assert report.success, report.failure
    grasps = [s for s in report.steps if s.primitive == "Grasp"][:2]
    assert [g.status for g in grasps] == ["success", "success"]
    held = grasps[0].label.split()[-1]
    assert grasps[1].message == f"{held} is already in the hand: nothing to do"
    assert len(report.placements) == 3 and report.placements[0]["error_m"] < 0.001
