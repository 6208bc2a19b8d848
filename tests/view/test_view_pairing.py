"""A viewer with a pairing secret: unpaired browsers watch, paired ones act.

Every client here speaks viser's real websocket protocol (``wire.py``), the
same messages the page sends, so the refusals are the server's, not the page's.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from pbd import geometry
from pbd.auth import SessionSecret
from pbd.view.editor_panel import EDITOR_GIZMO
from pbd.view.frame_editor import FrameRef
from pbd.view.poses import from_viser, to_viser
from pbd.view.server import ViewerServer
from pbd.view.teleop import GIZMO_NAME

from .conftest import make_viewer
from .wire import WireClient, wait_for

PRE_GRASP = FrameRef("wafer_tray", "pre_grasp")
SECRET = SessionSecret.generate()


@pytest.fixture
def paired_viewer(examples: Path) -> Iterator[ViewerServer]:
    v = make_viewer(examples, secret=SECRET)
    yield v
    v.stop()


def _connected(viewer: ViewerServer, n: int) -> bool:
    return len(viewer.server.get_clients()) >= n


def _refusals(viewer: ViewerServer, at_least: int) -> bool:
    return viewer.access.refused >= at_least


def test_an_unpaired_client_moves_nothing(paired_viewer: ViewerServer, examples: Path) -> None:
    viewer = paired_viewer
    source, panel = viewer.teleop, viewer.editor
    start = from_viser(source.gizmo.wxyz, source.gizmo.position)
    library = (examples / "objects" / "trays.json").read_text()
    target = geometry.transform(geometry.axis_angle((0, 0, 1), 0.4), (0.5, -0.1, 0.3))
    intruder = WireClient(viewer.port, f"/?token={SessionSecret.generate().token}")
    try:
        assert wait_for(lambda: _connected(viewer, 1) and viewer.access.panels)
        intruder.drag(GIZMO_NAME, *to_viser(target))
        intruder.set_value(source.clutch._impl.uuid, True)
        for handle in source.button_handles.values():
            intruder.click(handle._impl.uuid)
        intruder.set_value(panel.dropdown._impl.uuid, PRE_GRASP.label)
        intruder.click(panel.save_button._impl.uuid)
        assert wait_for(lambda: _refusals(viewer, 3 + 1 + 3 + 1 + 1))
    finally:
        intruder.close()
    assert source.read() is None and not source.engaged and source.clutch.value is False
    np.testing.assert_allclose(from_viser(source.gizmo.wxyz, source.gizmo.position), start,
                               atol=1e-9)  # fmt: skip
    assert panel.ref is None and panel.gizmo is None and panel.dropdown.value == "(none)"
    assert (examples / "objects" / "trays.json").read_text() == library


def test_a_paired_client_drives_and_an_unpaired_one_cannot_drag_its_frame(
    paired_viewer: ViewerServer,
) -> None:
    viewer = paired_viewer
    source, panel = viewer.teleop, viewer.editor
    target = geometry.transform(geometry.axis_angle((0, 0, 1), 0.4), (0.5, -0.1, 0.3))
    owner = WireClient(viewer.port, f"/?token={SECRET.token}")
    intruder = WireClient(viewer.port)
    try:
        # both connections handled (viser runs its connect callbacks after it counts the
        # client): the owner paired by its token, only the intruder given the panel
        access = viewer.access
        assert wait_for(lambda: len(access.paired) == 1 and len(access.panels) == 1)
        assert not access.paired & set(access.panels)
        owner.drag(GIZMO_NAME, *to_viser(target))
        owner.set_value(source.clutch._impl.uuid, True)
        assert wait_for(lambda: source.engaged)
        np.testing.assert_allclose(source.read().pose, target, atol=1e-9)
        owner.set_value(panel.dropdown._impl.uuid, PRE_GRASP.label)
        assert wait_for(lambda: panel.gizmo is not None)
        before = from_viser(panel.gizmo.wxyz, panel.gizmo.position)
        intruder.drag(EDITOR_GIZMO, *to_viser(geometry.transform(translation=(0, 0, 1.0))))
        intruder.set_value(source.clutch._impl.uuid, False)
        assert wait_for(lambda: _refusals(viewer, 4))
        np.testing.assert_allclose(from_viser(panel.gizmo.wxyz, panel.gizmo.position), before,
                                   atol=1e-9)  # fmt: skip
        assert panel.issues == [] and source.engaged
    finally:
        owner.close()
        intruder.close()


def test_typing_the_pairing_code_pairs_the_browser(paired_viewer: ViewerServer) -> None:
    viewer = paired_viewer
    source = viewer.teleop
    client = WireClient(viewer.port)
    try:
        assert wait_for(lambda: len(viewer.access.panels) == 1)
        ((client_id, panel),) = viewer.access.panels.items()
        client.set_value(panel.code._impl.uuid, "not-the-code")
        client.click(panel.button._impl.uuid)
        assert wait_for(lambda: "Wrong pairing code" in panel.note.content)
        assert not viewer.access.allows(client_id)
        client.set_value(panel.code._impl.uuid, SECRET.pairing_code.lower())
        client.click(panel.button._impl.uuid)
        assert wait_for(lambda: viewer.access.allows(client_id))
        assert viewer.access.panels == {}
        client.click(source.button_handles["grasp"]._impl.uuid)
        assert wait_for(lambda: (s := source.read()) is not None and s.buttons == {"grasp"})
    finally:
        client.close()
    assert wait_for(lambda: not viewer.access.allows(client_id))  # pairing ends with the tab


def test_the_pairing_url_carries_the_token_to_the_websocket(paired_viewer: ViewerServer) -> None:
    from urllib.parse import parse_qs, urlsplit

    url = paired_viewer.pairing_url
    socket_url = parse_qs(urlsplit(url).query)["websocket"][0]
    assert socket_url == f"ws://127.0.0.1:{paired_viewer.port}/?token={SECRET.token}"
    assert url.startswith(paired_viewer.url)
