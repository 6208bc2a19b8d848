"""``--input xr``: the headset page as a teach input, and the session's twin back to it.

:class:`XrPoseSource` is the WebSocket pose stream of ``ws://`` (the same
:class:`~pbd.teach.sources.StreamInbox`, so the same parsing, ordering, counting and
deadman) served by the XR page's own server (:class:`pbd.view.xr_server.XrServer`,
HTTPS + ``/stream``). :class:`XrFeedback` is a tick listener of the session that
publishes the twin (robot, objects, taught frames, the TCP's target, the point
cloud) and what the page's controllers need to know: whether the fingers touch
something (the controller's haptic pulse) and the menu of the actions feasible now.
"""

from __future__ import annotations

import ssl
from typing import Any

import numpy as np

from pbd import geometry
from pbd.auth import SessionSecret
from pbd.cell.interfaces import Table
from pbd.geometry import Matrix
from pbd.teach import buttons as B
from pbd.teach.sources import InboxSource, StreamInbox
from pbd.view.xr_assets import PageFiles
from pbd.view.xr_server import XrServer
from pbd.view.xr_twin import XrTwin

STATE_HZ = 30.0
"""Twin states per second of cell time (the page draws at the headset's rate)."""
TABLE_HEIGHT_M = 0.75
STAND_OFF_M = 0.9


def unregistered(table: Table) -> Matrix:
    """world_T_input before any registration: WebXR's frame is y up, -z ahead of where the
    session started; the table is put 0.9 m ahead at 0.75 m, its +y away from the person.
    Only so the twin stands upright in front of them; a 3-point registration puts it on
    the real cell."""
    rotation = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    origin = (table.center_x, table.center_y - STAND_OFF_M, -TABLE_HEIGHT_M)
    return geometry.transform(rotation, origin)


class XrPoseSource(InboxSource):
    """The XR page's controller stream as a teach source (``read() -> TeleopSample | None``)."""

    def __init__(
        self,
        twin: XrTwin,
        *,
        ssl_context: ssl.SSLContext,
        host: str = "127.0.0.1",
        port: int = 0,
        secret: SessionSecret | None = None,
        files: PageFiles | None = None,
    ) -> None:
        self.twin = twin
        self.authenticated = secret is not None
        self.inbox = StreamInbox("xr")
        self.server = XrServer(
            files or PageFiles(),
            twin.scene_message(),
            ssl_context=ssl_context,
            host=host,
            port=port,
            secret=secret,
            on_message=self.inbox.put,
            on_refused=self.inbox.refuse,
        )
        self.address = self.server.address

    def close(self) -> None:
        self.server.close()


def menu(session: Any) -> list[dict[str, str]]:
    """The actions feasible now, as the page's menu items (``button``, ``label``)."""
    items: list[dict[str, str]] = []
    grip = session.grip
    keyframes = session.keyframes
    if grip is None:
        near = session.object_in_view()
        if near is not None:
            for key in ("pre_grasp", "grasp"):
                label = key.replace("_", "-")
                items.append({"button": key, "label": f"save {label} of {near.instance_id}"})
        if "place" in keyframes:
            items.append({"button": "post_place", "label": "save post-place"})
    else:
        held = grip.instance_id
        items.append({"button": "post_grasp", "label": f"save post-grasp of {held}"})
        target = session.scene.target_under(held)
        if target is not None:
            for key in ("pre_place", "place"):
                label = key.replace("_", "-")
                items.append({"button": key, "label": f"{label} on {target.instance_id}"})
    items.append({"button": B.PERCEIVE, "label": "perceive"})
    if keyframes and not session.missing():
        items.append({"button": B.SAVE, "label": "save to the library"})
    if keyframes:
        last = max(keyframes.values(), key=lambda k: k.stamp)
        items.append({"button": B.UNDO, "label": f"undo {last.name.replace('_', '-')}"})
    return items


class XrFeedback:
    """Session tick listener: the twin and the controllers' feedback to the XR page."""

    def __init__(self, source: XrPoseSource, state_hz: float = STATE_HZ) -> None:
        self.source = source
        self.period = 1.0 / state_hz
        self._next = -float("inf")
        self._frame: Any = None

    def __call__(self, session: Any) -> None:
        now = session.cell.clock.now()
        if now < self._next:
            return
        self._next = now + self.period
        teleop = session.teleop
        targets = {}
        if teleop.target is not None:
            targets["tcp_target"] = session.cell.arm.world_T_base @ teleop.target
        feedback = {
            "contact": bool(session.cell.gripper.status().object_detected),
            "menu": menu(session),
            "missing": session.missing(),
        }
        twin, server = self.source.twin, self.source.server
        server.publish_state(
            twin.state_message(
                memory=session.memory,
                world_T_input=teleop.world_T_input,
                targets=targets,
                feedback=feedback,
            )
        )
        frame = session.eyes.last_frame
        if frame is not None and frame is not self._frame:
            self._frame = frame
            cloud = twin.cloud_message(frame)
            if cloud is not None:
                server.publish_cloud(cloud)
