"""The virtual handheld controller: gizmo moves, clutch and buttons reach the teleop source."""

from __future__ import annotations

import numpy as np

from pbd import geometry
from pbd.view.poses import to_viser
from pbd.view.server import ViewerServer
from pbd.view.teleop import GIZMO_NAME, TeleopSample

from .wire import WireClient, wait_for


def test_a_gizmo_drag_in_the_client_reaches_the_source(viewer: ViewerServer) -> None:
    source = viewer.teleop
    samples: list[TeleopSample] = []
    source.on_sample(samples.append)
    assert source.read() is None  # nothing moved yet
    target = geometry.transform(geometry.axis_angle((0, 0, 1), 0.4), (0.5, -0.1, 0.3))
    wxyz, position = to_viser(target)
    client = WireClient(viewer.port)
    try:
        client.drag(GIZMO_NAME, wxyz, position)
        assert wait_for(lambda: source.read() is not None and len(samples) >= 1)
    finally:
        client.close()
    sample = source.read()
    np.testing.assert_allclose(sample.pose, target, atol=1e-9)
    assert sample.engaged is False  # the clutch starts paused
    assert sample.buttons == frozenset()
    np.testing.assert_allclose(samples[-1].pose, target, atol=1e-9)


def test_clutch_and_buttons_from_the_client(viewer: ViewerServer) -> None:
    source = viewer.teleop
    samples: list[TeleopSample] = []
    source.on_sample(samples.append)
    client = WireClient(viewer.port)
    try:
        client.set_value(source.clutch._impl.uuid, True)
        assert wait_for(lambda: source.engaged)
        client.click(source.button_handles["grasp"]._impl.uuid)
        assert wait_for(lambda: any("grasp" in s.buttons for s in samples))
    finally:
        client.close()
    first = source.read()
    assert first.engaged is True
    assert first.buttons == frozenset({"grasp"})
    assert source.read().buttons == frozenset()  # a press is reported once


def test_programmatic_input_and_press_bookkeeping(viewer: ViewerServer) -> None:
    source = viewer.teleop
    stamps = []
    source.on_sample(lambda s: stamps.append(s.stamp))
    pose = geometry.transform(translation=(0.3, 0.2, 0.4))
    source.move_to(pose)
    source.set_engaged(True)
    source.press("waypoint")
    source.press("release")
    sample = source.read()
    np.testing.assert_allclose(sample.pose, pose)
    assert sample.engaged and sample.buttons == frozenset({"waypoint", "release"})
    assert stamps == sorted(stamps) and len(stamps) == 4
    source.set_engaged(False)
    assert source.read().engaged is False
    try:
        source.press("launch")
    except ValueError as exc:
        assert "unknown button" in str(exc)
    else:
        raise AssertionError("an unknown button must be refused")
