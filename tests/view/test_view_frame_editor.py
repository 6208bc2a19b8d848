"""The frame editor re-checks taught frames with the compiler's rules and saves valid ones."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pbd import geometry
from pbd.dsl.validate import validate_paths
from pbd.view.editor_panel import EDITOR_GIZMO
from pbd.view.frame_editor import FrameEditor, FrameRef, object_defs
from pbd.view.poses import to_viser
from pbd.view.server import ViewerServer

from .conftest import CELL
from .wire import WireClient, wait_for

PRE_GRASP = FrameRef("wafer_tray", "pre_grasp")


@pytest.fixture
def editor(examples: Path) -> FrameEditor:
    return FrameEditor(object_defs(examples / CELL))


def _trays(examples: Path) -> dict:
    return json.loads((examples / "objects" / "trays.json").read_text())


def test_lists_every_taught_frame(editor: FrameEditor) -> None:
    labels = [r.label for r in editor.frames()]
    assert "wafer_tray · grasp · pre_grasp" in labels
    assert "wafer_tray · place on stack_plate · place" in labels
    assert len(labels) == len(set(labels))


def test_rejects_an_off_axis_pre_grasp_and_leaves_the_file(
    editor: FrameEditor, examples: Path
) -> None:
    before = (examples / "objects" / "trays.json").read_bytes()
    off_axis = editor.current(PRE_GRASP)
    off_axis[0, 3] += 0.015  # 15 mm sideways of the approach axis
    issues = editor.check(PRE_GRASP, off_axis)
    assert [i.code for i in issues] == ["pre-grasp-axis"]
    assert issues[0].pointer == "/grasp/pre_grasp/position"
    result = editor.save(PRE_GRASP, off_axis)
    assert not result.saved
    assert (examples / "objects" / "trays.json").read_bytes() == before
    assert not list((examples / "objects").glob(".trays*"))  # no temp file left


def test_saves_a_valid_pre_grasp_atomically_and_the_file_stays_valid(
    editor: FrameEditor, examples: Path
) -> None:
    higher = editor.current(PRE_GRASP)
    higher[2, 3] += 0.03  # a longer standoff along the approach axis is fine
    assert editor.check(PRE_GRASP, higher) == []
    result = editor.save(PRE_GRASP, higher)
    assert result.saved, result.reports
    path = examples / "objects" / "trays.json"
    saved = _trays(examples)["objects"][0]["grasp"]["pre_grasp"]
    assert saved["frame"] == "object"
    assert saved["position"]["z"] == pytest.approx(0.1425)
    assert set(saved["orientation"]) == {"x", "y", "z", "w"}
    assert all(r.valid for r in validate_paths([path]))
    assert all(r.valid for r in validate_paths([examples / CELL]))
    assert not list(path.parent.glob(".trays*"))
    np.testing.assert_allclose(editor.current(PRE_GRASP), higher, atol=1e-6)


def test_place_frames_are_checked_with_the_place_rules(editor: FrameEditor) -> None:
    ref = FrameRef("wafer_tray", "pre_place", "stack_plate")
    tilted = editor.current(ref)
    tilted[:3, :3] = geometry.axis_angle((1, 0, 0), 0.2)
    assert [i.code for i in editor.check(ref, tilted)] == ["pre-place-orientation"]


def test_dragging_the_editor_gizmo_rechecks_and_saves(viewer: ViewerServer, examples: Path) -> None:
    panel = viewer.editor
    world_T_tray = viewer.cell.world.objects["wafer_tray#1"].pose
    off = panel.editor.current(PRE_GRASP)
    off[1, 3] += 0.01
    wxyz, position = to_viser(world_T_tray @ off)
    client = WireClient(viewer.port)
    try:
        client.set_value(panel.dropdown._impl.uuid, PRE_GRASP.label)  # a person picks it
        assert wait_for(lambda: panel.gizmo is not None and panel.ref == PRE_GRASP)
        assert panel.issues == []
        client.drag(EDITOR_GIZMO, wxyz, position)
        assert wait_for(lambda: [i.code for i in panel.issues] == ["pre-grasp-axis"])
        assert "pre-grasp-axis" in panel.verdict.content
        assert not panel.save().saved
        good = panel.editor.current(PRE_GRASP)
        good[2, 3] += 0.02
        wxyz, position = to_viser(world_T_tray @ good)
        client.drag(EDITOR_GIZMO, wxyz, position)
        assert wait_for(lambda: panel.issues == [] and "obeys" in panel.verdict.content)
    finally:
        client.close()
    assert panel.save().saved
    panel.select("(none)")
    assert panel.gizmo is None and EDITOR_GIZMO not in viewer.node_names()
    saved = _trays(examples)["objects"][0]["grasp"]["pre_grasp"]["position"]["z"]
    assert saved == pytest.approx(0.1325, abs=1e-6)
    # the scene now draws the new frame
    viewer.update()
    drawn = viewer.server.scene.get_handle_by_name("/frames/wafer_tray#1/pre_grasp")
    assert np.allclose(drawn.position, (world_T_tray @ good)[:3, 3], atol=1e-6)
