"""Headless Chromium drags the controller gizmo: an unpaired page moves nothing, a paired one does.

The drag is real mouse input (DevTools ``Input.dispatchMouseEvent``) on the
gizmo's handles near its x arrow, located by projecting it with the page's
own camera (the pose, field of view and canvas size the page reports to the
server). The paired page's same drag moving the controller shows that such a
drag does reach the gizmo; the unpaired page's reaching it shows in the
server's refusal count. Needs Debian's chromium at /usr/bin/chromium.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from pbd import geometry
from pbd.auth import SessionSecret
from pbd.view.poses import from_viser
from pbd.view.server import ViewerServer

from .chromium import CHROMIUM, Chromium
from .conftest import make_viewer
from .test_view_browser import scene_coverage
from .wire import wait_for

pytestmark = pytest.mark.skipif(
    not CHROMIUM.exists(), reason="Debian's chromium is not installed at /usr/bin/chromium"
)

GIZMO_SCALE = 0.15  # GizmoTeleopSource's default


def _client(viewer: ViewerServer, known: set[int], timeout: float = 60.0):
    """The newly connected browser (once its camera has been reported)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        for cid, client in viewer.server.get_clients().items():
            if cid not in known:
                known.add(cid)
                return client
        time.sleep(0.1)
    raise AssertionError("the page never connected")


def _pixel(camera, point: np.ndarray) -> np.ndarray:
    """Where the page draws a world point (viser's camera: OpenCV axes, vertical fov)."""
    world_T_cam = from_viser(camera.wxyz, camera.position)
    p = np.linalg.inv(world_T_cam) @ np.append(point, 1.0)
    f = 0.5 * camera.image_height / np.tan(0.5 * camera.fov)
    return np.array([camera.image_width / 2 + f * p[0] / p[2],
                     camera.image_height / 2 + f * p[1] / p[2]])  # fmt: skip


def _moved(pose: np.ndarray, start: np.ndarray) -> bool:
    dist = float(np.linalg.norm(pose[:3, 3] - start[:3, 3]))
    return dist > 0.005 or geometry.rotation_angle(pose[:3, :3], start[:3, :3]) > 0.02


def _drag_x_arrow(browser: Chromium, camera, gizmo, reached: Callable[[], bool]) -> bool:
    """Drag 60 px outwards from points along the gizmo's x arrow until ``reached()``."""
    pose = from_viser(gizmo.wxyz, gizmo.position)
    origin, axis = pose[:3, 3], pose[:3, 0]
    for frac in (0.6, 0.7, 0.5, 0.8, 0.4, 0.9):
        start = _pixel(camera, origin + frac * GIZMO_SCALE * axis)
        tip = _pixel(camera, origin + GIZMO_SCALE * axis)
        direction = (tip - _pixel(camera, origin)) / np.linalg.norm(tip - _pixel(camera, origin))
        x, y = map(float, start)
        mouse = dict(button="left", clickCount=1)
        browser.call("Input.dispatchMouseEvent", type="mouseMoved", x=x, y=y)
        browser.call("Input.dispatchMouseEvent", type="mousePressed", x=x, y=y, **mouse)
        for k in range(1, 7):
            dx, dy = map(float, start + direction * 10 * k)
            browser.call("Input.dispatchMouseEvent", type="mouseMoved", x=dx, y=dy,
                         button="left", buttons=1)  # fmt: skip
            time.sleep(0.05)
        browser.call("Input.dispatchMouseEvent", type="mouseReleased", x=dx, y=dy, **mouse)
        end = time.monotonic() + 3.0
        while time.monotonic() < end:
            if reached():
                return True
            time.sleep(0.05)
    return False


def test_a_page_without_the_token_cannot_move_the_gizmo(examples: Path, tmp_path: Path) -> None:
    secret = SessionSecret.generate()
    viewer = make_viewer(examples, secret=secret)
    source, known = viewer.teleop, set()
    start = from_viser(source.gizmo.wxyz, source.gizmo.position)
    try:
        intruder = Chromium(tmp_path / "intruder", viewer.url)
        try:
            intruder.wait_for_render(lambda im: scene_coverage(im) > 0.15)
            camera = _client(viewer, known).camera
            offered = wait_for(lambda: bool(viewer.access.panels), 30.0)
            assert offered, "the unpaired page should be offered the pairing panel"
            hit = _drag_x_arrow(intruder, camera, source.gizmo, lambda: viewer.access.refused > 0)
        finally:
            intruder.close()
        assert hit, "the drag never reached the gizmo"
        assert source.read() is None
        np.testing.assert_allclose(from_viser(source.gizmo.wxyz, source.gizmo.position), start,
                                   atol=1e-9)  # fmt: skip

        owner = Chromium(tmp_path / "owner", viewer.pairing_url)
        try:
            owner.wait_for_render(lambda im: scene_coverage(im) > 0.15)
            client = _client(viewer, known)
            assert wait_for(lambda: viewer.access.allows(client.client_id), 30.0)
            gizmo = source.gizmo

            def gizmo_moved() -> bool:
                return _moved(from_viser(gizmo.wxyz, gizmo.position), start)

            moved = _drag_x_arrow(owner, client.camera, gizmo, gizmo_moved)
        finally:
            owner.close()
        assert moved, "the paired page's drag did not move the controller"
        sample = source.read()
        assert sample is not None and _moved(sample.pose, start)
    finally:
        viewer.stop()
