"""The viewer's gizmo as the teaching input: clutch, buttons and motion reach the robot."""

from __future__ import annotations

import numpy as np
import pytest

from pbd.bt.engine import load_cell
from pbd.cli.view import cell_urdf
from pbd.teach import buttons as B
from pbd.teach.guidance import viewer_notes
from pbd.teach.session import TeachSession
from pbd.teach.viewer_input import ViewerInput
from pbd.view.frame_editor import object_defs
from pbd.view.server import ViewerServer

from .helpers import EXAMPLES, sim_cell


def test_gizmo_drives_the_tcp_and_its_buttons_mean_teaching_actions():
    cell_path = EXAMPLES / "cells" / "sim_panda.json"
    cell, objects = sim_cell(EXAMPLES)
    viewer = ViewerServer(
        cell,
        port=0,
        objects=object_defs(cell_path),
        urdf=cell_urdf(load_cell(cell_path)[0], cell_path.parent),
    )
    viewer.start()
    try:
        gizmo = viewer.teleop
        source = ViewerInput(gizmo)
        start = cell.arm.tcp_pose()
        gizmo.move_to(start)
        gizmo.set_engaged(True)
        gizmo.press("waypoint")
        sample = source.read()
        assert sample.engaged and sample.buttons == {B.NEXT_KEYFRAME}
        session = TeachSession(cell, objects, source)
        session.tick()
        up = start.copy()
        up[2, 3] += 0.03
        gizmo.move_to(up)
        for _ in range(250):
            session.tick()
        assert cell.arm.tcp_pose()[2, 3] - start[2, 3] == pytest.approx(0.03, abs=1e-3)
        assert np.allclose(cell.arm.tcp_pose()[:2, 3], start[:2, 3], atol=1e-3)
        gizmo.press("grasp")  # the viewer's grasp button closes the gripper
        session.tick()
        assert [e.kind for e in session.events][-1] in ("close", "refused")
        # The Teaching panel: the terminal's figures, kept current.
        session.tick_listeners.append(viewer_notes(viewer))
        session.tick()
        notes = viewer.notes.splitlines()
        assert notes[0] == f"fingertips {cell.arm.tcp_pose()[2, 3] * 1000:.0f} mm above the table"
        assert notes[-1].startswith("missing: pre_grasp")
    finally:
        viewer.stop()
        cell.close()
