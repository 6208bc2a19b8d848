"""The grasp force taught from the part: every example part from scratch, and refusals."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pbd import geometry
from pbd.bt.engine import Engine
from pbd.dsl.objects import ObjectType
from pbd.teach.grasp_force import (
    REFUSE_FRACTION,
    TARGET_FRACTION,
    contact_area,
    first_force,
    next_force,
    pressure_problem,
)
from pbd.teach.session import TeachOptions, TeachSession
from pbd.teach.sources import ScriptSource
from pbd.teach.task_builder import write_task

from .helpers import EXAMPLES, TAUGHT_GRASP, copy_examples, pick_place_demo, sim_cell

PARTS = {
    # graspable type: (cell, library, instance, target instance)
    "wafer_tray": ("sim_panda", "trays.json", "wafer_tray#1", "stack_plate#20"),
    "part_a": ("sim_sorting", "parts.json", "part_a#101", "bin_a#121"),
    "part_b": ("sim_sorting", "parts.json", "part_b#111", "bin_b#122"),
}


def _matrix(pose: dict) -> np.ndarray:
    p, q = pose["position"], pose["orientation"]
    return geometry.transform(
        geometry.quat_to_matrix(q["x"], q["y"], q["z"], q["w"]), (p["x"], p["y"], p["z"])
    )


def _forget(library, name: str, target: str) -> tuple[dict, dict]:
    """Remove the type's taught grasp and its placement on ``target``; return them."""
    data = json.loads(library.read_text())
    entry = next(e for e in data["objects"] if e["name"] == name)
    grasp, place = entry.pop("grasp"), entry["place_on"].pop(target)
    library.write_text(json.dumps(data, indent=2) + "\n")
    return grasp, place


def _tray() -> ObjectType:
    data = json.loads((EXAMPLES / "objects" / "trays.json").read_text())
    return ObjectType.model_validate(data["objects"][0])


def test_contact_area_is_the_pad_overlap_with_the_part():
    tray = _tray()  # 25 mm high; the grasp closes 13 mm above its base, TCP z down
    area = contact_area(tray, TAUGHT_GRASP["grasp"])
    # pad 22 mm wide (the tray is wider) x from the fingertip 9.5 mm below the TCP up to
    # the tray's top 12 mm above it
    assert area == pytest.approx(0.022 * 0.0215, rel=1e-6)
    above = geometry.transform(TAUGHT_GRASP["grasp"][:3, :3], (0.0, 0.0, 0.1))
    assert contact_area(tray, above) == 0.0  # the fingers end above the part


def test_forces_start_low_and_correct_on_the_measured_response():
    limit, area = 60_000.0, 4.7e-4
    start = first_force(limit, area, 70.0)
    assert 0.1 <= start < TARGET_FRACTION * limit * area
    # a pad measuring 6.7 kPa per N: the next squeeze lands on the target, rounded down
    target = TARGET_FRACTION * limit
    again = next_force(start, 6700.0 * start, target, 70.0)
    assert target * 0.98 <= 6700.0 * again <= target
    assert next_force(10.0, 1000.0, target, 70.0) == 70.0  # never above the gripper


def test_a_pressure_at_the_limit_is_refused_with_the_force_to_use():
    tray = _tray()
    assert pressure_problem(tray, 0.8 * 60_000, 5.0) is None
    problem = pressure_problem(tray, 60_300.0, 10.0)
    assert problem is not None and "60.3 kPa" in problem and "60.0 kPa" in problem
    assert "--force 6.9" in problem  # 10 N x 42 kPa / 60.3 kPa, rounded down
    assert pressure_problem(tray, REFUSE_FRACTION * 60_000 - 1, 10.0) is None


@pytest.mark.parametrize("name", sorted(PARTS))
def test_every_example_part_taught_from_scratch_with_defaults_runs(tmp_path, name):
    cell_name, lib_name, instance, target = PARTS[name]
    examples = copy_examples(tmp_path)
    library = examples / "objects" / lib_name
    target_type = target.split("#")[0]
    grasp, place = _forget(library, name, target_type)
    frames = {k: _matrix(grasp[k]) for k in ("pre_grasp", "grasp", "post_grasp")}
    places = {k: _matrix(place[k]) for k in ("pre_place", "place", "post_place")}
    cell, objects = sim_cell(examples, cell_name)
    assert objects[name].grasp is None
    try:
        script = pick_place_demo(cell, instance, target, frames, places, close_wait=3.0)
        source = ScriptSource(script.lines, cell.clock.now)
        session = TeachSession(cell, objects, source, library=library, options=TeachOptions())
        session.run_until(lambda: source.finished, script.t + 1.0)
    finally:
        cell.close()
    kinds = [e.kind for e in session.events]
    assert "saved" in kinds and "refused" not in kinds, list(session.events)
    limit = objects[name].fragility.max_contact_pressure
    assert session.pressure.max < REFUSE_FRACTION * limit
    taught = objects[name].grasp
    assert taught is not None and taught.pressure.max > session.pressure.max * 1.05
    task = examples / "demo_task.json"
    write_task(task, "demo", session.actions, library)
    with Engine.load(task, examples / "cells" / f"{cell_name}.json") as engine:
        report = engine.run()
    assert report.success, report.failure
    assert len(report.placements) == 1


def test_a_forced_squeeze_at_the_limit_is_refused_and_nothing_saved(tmp_path):
    examples = copy_examples(tmp_path)
    library = examples / "objects" / "trays.json"
    grasp, _ = _forget(library, "wafer_tray", "stack_plate")
    before = library.read_text()
    frames = {k: _matrix(grasp[k]) for k in ("pre_grasp", "grasp", "post_grasp")}
    cell, objects = sim_cell(examples)
    try:
        script = pick_place_demo(cell, "wafer_tray#1", "stack_plate#20", frames, None)
        source = ScriptSource(script.lines, cell.clock.now)
        options = TeachOptions(force=10.0)
        session = TeachSession(cell, objects, source, library=library, options=options)
        session.run_until(lambda: source.finished, script.t + 1.0)
    finally:
        cell.close()
    refused = [e.message for e in session.events if e.kind == "refused"]
    assert any(m.startswith("post_grasp: post_grasp not captured") for m in refused), refused
    assert any("--force" in m and "fragility limit" in m for m in refused), refused
    assert "saved" not in [e.kind for e in session.events]
    assert library.read_text() == before
