"""A scripted demonstration of the tray grasp and placement -> object entry and task."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pbd import geometry
from pbd.bt.engine import Engine
from pbd.dsl.validate import validate_paths
from pbd.teach.session import TeachSession
from pbd.teach.sources import ScriptSource
from pbd.teach.task_builder import write_task

from .helpers import TAUGHT_GRASP, TAUGHT_PLACE, copy_examples, sim_cell, tray_demo


@pytest.fixture(scope="module")
def taught(tmp_path_factory):
    """Run the scripted demonstration once; the tests below read what it produced."""
    tmp = tmp_path_factory.mktemp("teach")
    examples = copy_examples(tmp)
    library = examples / "objects" / "trays.json"
    cell, objects = sim_cell(examples)
    try:
        script = tray_demo(cell)
        source = ScriptSource(script.lines, cell.clock.now)
        session = TeachSession(cell, objects, source, library=library, demonstration_id="demo-7")
        session.run_until(lambda: source.finished, script.t + 1.0)
    finally:
        cell.close()
    return examples, library, session


def _entry(library, name="wafer_tray"):
    data = json.loads(library.read_text())
    return next(e for e in data["objects"] if e["name"] == name)


def _matrix(pose: dict) -> np.ndarray:
    p, q = pose["position"], pose["orientation"]
    return geometry.transform(
        geometry.quat_to_matrix(q["x"], q["y"], q["z"], q["w"]), (p["x"], p["y"], p["z"])
    )


def _close(a, b, pos=1e-3, rot=0.01):
    return (
        np.linalg.norm(a[:3, 3] - b[:3, 3]) <= pos
        and geometry.rotation_angle(a[:3, :3], b[:3, :3]) <= rot
    )


def test_every_keyframe_is_captured_and_saved(taught):
    _, _, session = taught
    assert session.missing() == []
    kinds = [e.kind for e in session.events]
    assert "saved" in kinds and "refused" not in kinds, list(session.events)


def test_taught_grasp_matches_the_demonstrated_frames(taught):
    _, library, _ = taught
    grasp = _entry(library)["grasp"]
    for name, demonstrated in TAUGHT_GRASP.items():
        assert grasp[name]["frame"] == "object"
        assert _close(_matrix(grasp[name]), demonstrated), (name, grasp[name])
    assert grasp["gripper"]["opening_width"] == pytest.approx(0.08, abs=1e-4)
    assert grasp["gripper"]["force"] == 5.0


def test_pressure_range_comes_from_the_tactile_readings(taught):
    _, library, session = taught
    pressure = _entry(library)["grasp"]["pressure"]
    stats = session.pressure
    assert stats is not None and stats.samples >= 10
    assert pressure["min"] < stats.min <= stats.max < pressure["max"]
    assert pressure["max"] <= 60000.0  # the tray's fragility


def test_taught_placement_matches_and_provenance_is_filled(taught):
    _, library, _ = taught
    entry = _entry(library)
    place = entry["place_on"]["stack_plate"]
    for name, demonstrated in TAUGHT_PLACE.items():
        assert _close(_matrix(place[name]), demonstrated), (name, place[name])
    assert entry["place_on"]["wafer_tray"]["place"]["position"]["z"] == 0.025  # untouched
    assert entry["provenance"]["demonstration"] == "demo-7"
    assert entry["provenance"]["taught_at"].endswith("Z")


def test_library_is_valid_and_keeps_its_layout(taught):
    _, library, _ = taught
    assert all(r.valid for r in validate_paths([library]))
    text = library.read_text()
    assert text.startswith('{\n  "$schema": "../../schemas/objects.schema.json"')
    assert text.endswith("}\n")


def test_stacking_task_runs_with_the_taught_grasp(taught):
    examples, _, _ = taught
    cell_path = examples / "cells" / "sim_panda.json"
    with Engine.load(examples / "wafer_tray_stacking.json", cell_path) as engine:
        report = engine.run()
    assert report.success, report.failure
    assert len(report.placements) == 3


def test_demonstrated_task_validates_and_runs(taught):
    examples, library, session = taught
    task_path = examples / "demo_task.json"
    doc = write_task(task_path, "demo", session.actions, library, session.sightings).document
    assert [s["type"] for s in doc["steps"]] == ["Move", "Perceive", "Grasp", "Place"]
    assert doc["steps"][2]["object"] == "wafer_tray#1"
    assert doc["steps"][3]["on"] == "stack_plate#20"
    with Engine.load(task_path, examples / "cells" / "sim_panda.json") as engine:
        report = engine.run()
    assert report.success, report.failure
