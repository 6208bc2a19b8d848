"""3-point registration recovers a known frame and reports the residual."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from pbd import geometry
from pbd.dsl.cell import TableSpec
from pbd.dsl.validate import validate_paths
from pbd.teach.registration import (
    RegistrationError,
    frame_from_points,
    load_registration,
    register,
    save_registration,
    table_marks,
)

from .helpers import EXAMPLES


def _apply(t, p):
    return t[:3, :3] @ p + t[:3, 3]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_recovers_a_known_frame(seed):
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=3)
    truth = geometry.transform(geometry.axis_angle(axis, rng.uniform(0, np.pi)), rng.normal(size=3))
    marks = table_marks(TableSpec())
    input_T_world = geometry.invert(truth)
    touched = [_apply(input_T_world, m) for m in marks]
    reg = register(touched, marks)
    assert np.allclose(reg.world_T_input, truth, atol=1e-9)
    assert reg.residual_rms < 1e-9


def test_residual_reports_a_slipped_touch():
    marks = table_marks(TableSpec())
    touched = [m.copy() for m in marks]
    touched[1] = touched[1] + np.array([0.004, 0.0, 0.0])  # slipped 4 mm along the edge
    reg = register(touched, marks)
    assert 0.0035 < reg.residual_max <= 0.0045
    assert reg.residual_rms > 0.0005


def test_frame_axes_follow_the_annotation():
    f = frame_from_points((1, 1, 0), (2, 1, 0), (1.3, 3, 0))
    assert np.allclose(f[:3, 0], (1, 0, 0)) and np.allclose(f[:3, 2], (0, 0, 1))
    with pytest.raises(RegistrationError):
        frame_from_points((0, 0, 0), (1, 0, 0), (2, 0, 0))
    with pytest.raises(RegistrationError):
        frame_from_points((0, 0, 0), (0.01, 0, 0), (0, 1, 0))


def test_saved_into_the_cell_file_and_loaded_back(tmp_path):
    cell = tmp_path / "cell.json"
    shutil.copytree(EXAMPLES / "objects", tmp_path / "objects")
    text = (EXAMPLES / "cells" / "sim_panda.json").read_text()
    cell.write_text(text.replace("../objects/", "objects/"))
    marks = table_marks(TableSpec())
    truth = geometry.transform(geometry.axis_angle((0, 0, 1), 0.4), (0.1, -0.2, 0.8))
    reg = register([_apply(geometry.invert(truth), m) for m in marks], marks)
    assert save_registration(cell, "headset", reg) == cell
    save_registration(cell, "controller", reg)
    data = json.loads(cell.read_text())
    assert set(data["registrations"]) == {"headset", "controller"}
    assert data["registrations"]["headset"]["residual_rms_m"] == 0.0
    assert validate_paths([cell])[0].valid
    assert np.allclose(load_registration(cell, "headset"), truth, atol=1e-5)
    assert load_registration(cell, "nope") is None


def test_a_registration_never_breaks_the_cell_file(tmp_path):
    cell = tmp_path / "cell.json"
    cell.write_text('{"schema_version": 1, "kind": "cell", "name": "x"}')  # no camera: invalid
    before = cell.read_text()
    marks = table_marks(TableSpec())
    reg = register(marks, marks)
    with pytest.raises(RegistrationError):
        save_registration(cell, "headset", reg)
    assert cell.read_text() == before
    assert not list(tmp_path.glob(".*.tmp"))


def test_three_touches_with_the_controller_register_it_in_a_session(tmp_path):
    from pbd.teach.session import TeachSession
    from pbd.teach.sources import ScriptLine, ScriptSource

    from .helpers import EXAMPLES, sim_cell

    cell, objects = sim_cell(EXAMPLES)
    try:
        truth = geometry.transform(geometry.axis_angle((0.2, 0.1, 1), 2.0), (1.5, -0.4, 0.9))
        marks = table_marks(TableSpec(size_x=1.2, size_y=1.0, center_x=0.45, center_y=0.0))
        lines = []
        for k, mark in enumerate(marks):
            device = geometry.transform(None, _apply(geometry.invert(truth), mark))
            lines.append(ScriptLine(0.5 * k, device, None, False, frozenset({"register_point"})))
        source = ScriptSource(lines, cell.clock.now)
        session = TeachSession(cell, objects, source)
        saved = []
        session.on_registered = saved.append
        session.run_until(lambda: source.finished, 3.0)
    finally:
        cell.close()
    assert len(saved) == 1
    assert np.allclose(session.teleop.world_T_input, truth, atol=1e-9)
    assert "registered" in [e.kind for e in session.events]
