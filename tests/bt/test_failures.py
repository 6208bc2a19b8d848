"""Failures the engine must name, retry or route around, each made honestly by the sim.

- a required object missing from the cell: Perceive fails and names it;
- a frame out of reach: ``pbd validate --cell`` reports it at the step, and the run fails there;
- a grasp the gripper cannot make (too weak for the taught pressure minimum): the Retry
  retries it, the Fallback takes its alternative;
- a fragile part (taught maximum below what the commanded force produces): Grasp opens
  the gripper, and the pressure never went past the maximum by more than one control
  step of the force ramp.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from pbd.cell.sim.cell import SimCell
from pbd.cli import app

from .helpers import (
    PANDA_CELL,
    STACKING,
    TENDING,
    Run,
    edit,
    object_type,
    put,
    run,
    start,
)


def _cell_copy(examples: Path, name: str, change) -> Path:
    """A variant of the sim_panda cell next to it (so its relative includes still resolve)."""
    cell = examples / "cells" / f"{name}.json"
    cell.write_text((examples / PANDA_CELL).read_text())
    return edit(cell, change)


# -- a missing object ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def no_plate(examples: Path) -> Run:
    def remove_plate(cell: dict) -> None:
        scene = cell["scene"]
        scene["instances"] = [i for i in scene["instances"] if i["type"] != "stack_plate"]

    return run(examples / STACKING, _cell_copy(examples, "no_plate", remove_plate))


def test_missing_object_fails_perceive_naming_it(no_plate: Run) -> None:
    report = no_plate.report
    assert not report.success
    assert report.status == "failure"
    failed = [s for s in report.steps if s.status == "failure"]
    assert [(s.pointer, s.primitive) for s in failed] == [("/steps/2", "Perceive")]
    missing, _, seen = failed[0].message.partition("; ")
    assert missing.endswith(": stack_plate")  # the trays were found
    # what was seen, and from where: the survey pose's camera and the three trays
    camera = "camera at (+0.492, +0.008, +0.693) m looking (+0.00, +0.00, -1.00)"
    assert seen.startswith(f"seen from the {camera}: ")
    for tray in ("wafer_tray#1 at (+0.520, -0.080) m", "wafer_tray#2", "wafer_tray#3"):
        assert tray in seen
    assert report.failure.startswith("step survey the table (/steps/2): not found within")
    assert not report.placements
    assert no_plate.kinds("run_finished")[-1].message == "failure"


# -- an unreachable frame -----------------------------------------------------------------

FAR = (0.82, 0.0, 3.14159)
"""Near the edge of the Panda's reach, facing the robot so its tag stays in the survey view."""


@pytest.fixture(scope="module")
def far_cell(examples: Path) -> Path:
    return _cell_copy(examples, "far_tray", lambda cell: put(cell, "wafer_tray", 3, *FAR))


def test_validate_reports_the_unreachable_grasp(examples: Path, far_cell: Path) -> None:
    result = CliRunner().invoke(
        app, ["validate", str(examples / STACKING), "--cell", str(far_cell), "--format", "json"]
    )
    assert result.exit_code == 1, result.output
    files = json.loads(result.stdout)["files"]
    unreachable = [d for f in files for d in f["diagnostics"] if d["code"] == "unreachable"]
    assert unreachable, files
    assert {d["pointer"] for d in unreachable} == {"/steps/3/steps/0/steps/0/object"}
    assert all("wafer_tray#3" in d["message"] for d in unreachable)
    assert not any("wafer_tray#1" in d["message"] or "wafer_tray#2" in d["message"]
                   for d in unreachable)  # fmt: skip


def test_validate_on_the_shipped_cell_finds_everything_reachable(examples: Path) -> None:
    result = CliRunner().invoke(
        app, ["validate", str(examples / STACKING), "--cell", str(examples / PANDA_CELL)]
    )
    assert result.exit_code == 0, result.output
    assert "unreachable" not in result.output


GRASP_TIMEOUT_S = 15.0
"""Twice what a reachable tray's Grasp takes; half the default, to keep the test short."""


def test_run_fails_clearly_at_the_unreachable_grasp(examples: Path, far_cell: Path) -> None:
    task = examples / "stacking_short_timeout.json"
    task.write_text((examples / STACKING).read_text())
    edit(task, lambda t: t["steps"][3]["steps"][0]["steps"][0].update(timeout=GRASP_TIMEOUT_S))
    result = run(task, far_cell)
    report = result.report
    assert not report.success
    # the two reachable trays are stacked, the far one is tried (and retried) and given up
    assert sorted(p["object"] for p in report.placements) == ["wafer_tray#1", "wafer_tray#2"]
    failed = [s for s in report.steps if s.status == "failure"]
    assert [s.label for s in failed] == ["Grasp wafer_tray#3"] * 2
    assert {s.pointer for s in failed} == {"/steps/3/steps/0/steps/0"}
    assert report.failure.startswith("step Grasp wafer_tray#3 (/steps/3/steps/0/steps/0): ")
    # the cause is named before the arm moves: a goal it cannot reach, not the object
    far = re.search(
        r"moving to pre-grasp: the pose is not reachable within the joint limits \(the IK "
        r"misses it by (\d+\.\d) mm, \d+\.\d deg\); the arm did not move there$",
        report.failure,
    )
    assert far is not None and float(far.group(1)) > 1.0, report.failure
    assert result.engine.cell.world.objects["wafer_tray#3"].resting_on == "table"


# -- a grasp the gripper cannot make ------------------------------------------------------

WEAK_GRIPPER_N = 1.0
"""Far too weak for the trays' taught minimum contact pressure."""


@pytest.fixture(scope="module")
def weak_cell(examples: Path) -> Path:
    def weaken(cell: dict) -> None:
        cell["gripper"]["max_force"] = WEAK_GRIPPER_N

    return _cell_copy(examples, "weak_gripper", weaken)


def test_failed_grasp_is_retried(examples: Path, weak_cell: Path) -> None:
    library = json.loads((examples / "objects" / "trays.json").read_text())
    taught_min_kpa = object_type(library, "wafer_tray")["grasp"]["pressure"]["min"] / 1000
    result = run(examples / STACKING, weak_cell)
    assert not result.report.success
    retried = result.kinds("step_retried")
    assert [(e.pointer, e.message) for e in retried] == [("/steps/3/steps/0", "attempt 2 of 2")]
    grasps = [s for s in result.report.steps if s.primitive == "Grasp"]
    assert len(grasps) == 2  # the first attempt and the one retry
    assert {s.label for s in grasps} == {grasps[0].label}  # the same tray both times
    for grasp in grasps:
        assert grasp.status == "failure"
        assert grasp.message.startswith("unstable closure: contact pressure ")
        assert grasp.message.endswith(f"stays below the taught minimum {taught_min_kpa:.1f} kPa")
    # between the attempts the body starts again from its first step
    kinds = [e.kind for e in result.events if e.pointer.startswith("/steps/3/steps/0")]
    assert kinds == ["step_started", "step_failed", "step_retried", "step_started", "step_failed"]
    # the gripper let the tray go: it still rests on the table, nothing is held
    world = result.engine.cell.world
    assert world.held() is None
    assert all(o.resting_on == "table" for o in world.objects.values()
               if o.object_type == "wafer_tray")  # fmt: skip


def test_failed_grasp_takes_the_fallback(examples: Path, weak_cell: Path) -> None:
    result = run(examples / TENDING, weak_cell)
    report = result.report
    assert not report.success
    started = [e.pointer for e in result.kinds("step_started")]
    alternative = [
        "/steps/3/alternatives/1/steps/0",
        "/steps/3/alternatives/1/steps/1",
        "/steps/3/alternatives/1/steps/2",
    ]
    assert started[3:] == ["/steps/3/alternatives/0", *alternative]
    status = {(s.pointer, s.primitive): s.status for s in report.steps}
    assert status[("/steps/3/alternatives/0", "Grasp")] == "failure"
    assert status[("/steps/3/alternatives/1/steps/0", "LookAt")] == "success"
    assert status[("/steps/3/alternatives/1/steps/1", "Perceive")] == "success"
    assert status[("/steps/3/alternatives/1/steps/2", "Grasp")] == "failure"
    assert report.failure.startswith(
        "step Grasp wafer_tray#1 (/steps/3/alternatives/1/steps/2): unstable closure"
    )
    # nothing after the fallback ran
    assert not any(s.pointer.startswith(("/steps/4", "/steps/5")) for s in report.steps)


# -- a fragile part -----------------------------------------------------------------------

FRAGILE_MAX_PA = 21250.0
"""Well below what the trays' taught grasp force makes on the pads."""
NOISE_ALLOWANCE_PA = 250.0
"""A few standard deviations of the tactile reading's noise, Pa."""


def test_fragile_part_is_protected(examples: Path) -> None:
    library = examples / "objects" / "fragile_trays.json"
    library.write_text((examples / "objects" / "trays.json").read_text())
    edit(
        library,
        lambda lib: object_type(lib, "wafer_tray")["grasp"]["pressure"].update(max=FRAGILE_MAX_PA),
    )

    def use_fragile(cell: dict) -> None:
        cell["objects"] = [{"include": "../objects/fragile_trays.json"}]

    cell = _cell_copy(examples, "fragile", use_fragile)
    task = examples / "fragile_stacking.json"
    task.write_text((examples / STACKING).read_text())
    edit(task, lambda t: t.update(objects=[{"include": "objects/fragile_trays.json"}]))

    engine, events = start(task, cell)
    sim: SimCell = engine.cell
    taught_force = object_type(json.loads(library.read_text()), "wafer_tray")["grasp"]["gripper"]
    samples: list[tuple[float, float]] = []
    """(squeezing force N, tactile pressure Pa) of every control step with the fingers on it."""

    def record(c: SimCell) -> None:
        if c.gripper.contact is not None:
            samples.append((c.gripper.force, c.tactile.pressure()))

    sim.on_step = record
    try:
        report = engine.run()
    finally:
        engine.close()

    assert not report.success
    grasps = [s for s in report.steps if s.primitive == "Grasp"]
    assert len(grasps) == 2  # the Retry tried once more, and was refused again
    for grasp in grasps:
        assert grasp.status == "failure"
        assert grasp.message.startswith("fragile part protected: contact pressure")
        assert grasp.message.endswith("exceeds the taught maximum 21.2 kPa; gripper opened")
    forces, pressures = np.array(samples).T
    assert pressures.max() > FRAGILE_MAX_PA  # the limit was reached (the test is not vacuous)
    # one control step of the force ramp, in pressure: the sensor's Pa per N (from this run)
    loaded = forces > 1.0
    pa_per_n = float(np.median(pressures[loaded] / forces[loaded]))
    one_step_ramp = pa_per_n * sim.gripper.force_rate * sim.clock.period
    assert pressures.max() <= FRAGILE_MAX_PA + one_step_ramp + NOISE_ALLOWANCE_PA
    # the taught force alone would have gone far past the maximum
    assert pa_per_n * taught_force["force"] > FRAGILE_MAX_PA + 5 * one_step_ramp
    assert sim.gripper.contact is None  # the gripper opened
    assert sim.world.held() is None
    assert all(o.resting_on == "table" for o in sim.world.objects.values()
               if o.object_type == "wafer_tray")  # fmt: skip
    assert [e.kind for e in events].count("step_retried") == 1


# -- a device lost mid-run ----------------------------------------------------------------


def test_lost_tactile_sensor_fails_the_run_naming_it(examples: Path) -> None:
    """The tactile driver is closed under the running task: the run fails, the arm holds."""
    engine, events = start(examples / TENDING, examples / PANDA_CELL)
    with engine:
        engine.cell.tactile.sensor.close()  # the sensor's link goes away
        report = engine.run()
    assert report.status == "failure"
    # the first Grasp opens the gripper, which needs the tactile stream: that step is cut
    interrupted = [s for s in report.steps if s.status == "interrupted"]
    assert [(s.pointer, s.primitive) for s in interrupted] == [("/steps/3/alternatives/0", "Grasp")]
    assert report.failure.startswith(
        "step Grasp wafer_tray#1 (/steps/3/alternatives/0): the cell failed: tactile sensor at "
    )
    assert engine.cell.arm.goal is None  # holding
    assert [e.kind for e in events][-2:] == ["step_interrupted", "run_finished"]
