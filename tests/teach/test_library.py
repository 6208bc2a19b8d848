"""Taught blocks: the pressure range, the alignment, and a save the frame rules refuse."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pbd import geometry
from pbd.dsl.validate import validate_paths
from pbd.teach.keyframes import Keyframe, PressureStats, grasp_params, pressure_range
from pbd.teach.library import TeachRejected, read_library, save_taught
from pbd.teach.session import TeachSession

from .helpers import DOWN, EXAMPLES, copy_examples, sim_cell

STATS = PressureStats(30, 30000.0, 34000.0, 32000.0)


def _tray(library):
    from pbd.cli.teach import load_library

    return load_library(library)["wafer_tray"]


def _keyframes(pre_offset=(0.0, 0.0, 0.0)) -> dict[str, Keyframe]:
    poses = {
        "pre_grasp": geometry.transform(DOWN, np.add((0.0, 0.0, 0.09), pre_offset)),
        "grasp": geometry.transform(DOWN, (0.0, 0.0, 0.013)),
        "post_grasp": geometry.transform(DOWN, (0.0, 0.0, 0.08)),
    }
    return {k: Keyframe(k, m, m, "wafer_tray#1", 0.0, 0.08) for k, m in poses.items()}


def test_pressure_range_widens_the_readings_within_the_fragility():
    tray = _tray(EXAMPLES / "objects" / "trays.json")
    r = pressure_range(STATS, tray)
    assert r.min == 21000.0 and r.max == 44200.0
    hard = pressure_range(PressureStats(5, 50000.0, 58000.0, 55000.0), tray)
    assert hard.max == 60000.0  # clamped to max_contact_pressure
    assert pressure_range(PressureStats(5, 100.0, 200.0, 150.0), tray).min == 1000.0


def test_small_deviations_are_aligned_and_reported():
    tray = _tray(EXAMPLES / "objects" / "trays.json")
    notes: list[str] = []
    g = grasp_params(
        _keyframes((0.0015, -0.001, 0.0)), tray, STATS, force=5.0, closing_speed=0.02, notes=notes
    )
    assert g.pre_grasp.position.x == 0.0 and g.pre_grasp.position.y == 0.0
    assert notes and "pre_grasp aligned onto the approach axis: moved 1.8 mm" in notes[0]


def test_a_save_the_frame_rules_refuse_leaves_the_file_untouched(tmp_path):
    examples = copy_examples(tmp_path)
    library = examples / "objects" / "trays.json"
    before = library.read_bytes()
    tray = _tray(library)
    bad = grasp_params(_keyframes((0.03, 0.0, 0.0)), tray, STATS, force=5.0, closing_speed=0.02)
    with pytest.raises(TeachRejected) as exc:
        save_taught(library, tray, grasp=bad, provenance=tray.provenance)
    assert "pre-grasp-axis" in str(exc.value)
    assert library.read_bytes() == before
    assert not list(library.parent.glob(".trays.json.*"))  # no temp file left behind


def test_a_good_save_changes_only_the_taught_block(tmp_path):
    examples = copy_examples(tmp_path)
    library = examples / "objects" / "trays.json"
    before = read_library(library)
    tray = _tray(library)
    good = grasp_params(_keyframes(), tray, STATS, force=5.0, closing_speed=0.02)
    save_taught(library, tray, grasp=good, provenance=tray.provenance)
    after = read_library(library)
    assert all(r.valid for r in validate_paths([library]))
    assert after["objects"][1:] == before["objects"][1:]
    changed = {k for k in after["objects"][0] if after["objects"][0][k] != before["objects"][0][k]}
    assert changed == {"grasp"}
    assert list(after) == list(before)  # key order kept
    assert json.loads(library.read_text())["objects"][0]["grasp"]["pressure"]["min"] == 21000.0


def test_a_refused_save_in_a_session_is_an_event_not_a_crash(tmp_path):
    examples = copy_examples(tmp_path)
    cell, objects = sim_cell(examples)
    try:
        session = TeachSession(
            cell, objects, source=_Silent(), library=examples / "objects" / "trays.json"
        )
        session.press("save")
        session.press("post_place")
    finally:
        cell.close()
    refused = [e.message for e in session.events if e.kind == "refused"]
    assert refused[0].startswith("save: nothing taught yet")
    assert refused[1].startswith("post_place: post_place needs the taught object in the gripper")


class _Silent:
    def read(self):
        return None
