"""A minimal viser client speaking the browser's wire protocol (msgpack over a websocket).

The browser sends exactly these messages when a person drags a gizmo or
clicks a button; sending them from a test exercises the real server path
(socket, decoding, dispatch, callbacks) without a browser.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import msgspec.msgpack
import viser
import zstandard
from websockets.sync.client import ClientConnection, connect

Nodes = dict[str, list[dict]]
"""The scene messages a client received, by node name, in order."""


class WireClient:
    """One connected viser client (``path``: e.g. ``/?token=...``, as a paired page opens it)."""

    def __init__(self, port: int, path: str = "") -> None:
        self.ws: ClientConnection = connect(
            f"ws://127.0.0.1:{port}{path}",
            subprotocols=[f"viser-v{viser.__version__}"],  # type: ignore[list-item]
            max_size=None,
            open_timeout=10,
        )
        # The browser reports its camera first; viser counts a client as
        # connected (and dispatches its GUI events) from that message on.
        self.send(
            "ViewerCameraMessage",
            wxyz=[1.0, 0.0, 0.0, 0.0],
            position=[2.0, 0.0, 1.0],
            fov=1.3,
            near=0.01,
            far=100.0,
            image_height=800,
            image_width=1280,
            look_at=[0.0, 0.0, 0.0],
            up_direction=[0.0, 0.0, 1.0],
        )

    def send(self, message_type: str, **fields) -> None:
        self.ws.send(msgspec.msgpack.encode({"type": message_type, **fields}))

    def drag(self, name: str, wxyz, position) -> None:
        """Drag a transform gizmo: start, one update, end (as the browser does)."""
        self.send("TransformControlsDragStartMessage", name=name, owner="")
        self.send(
            "TransformControlsUpdateMessage",
            name=name,
            wxyz=list(map(float, wxyz)),
            position=list(map(float, position)),
            owner="",
        )
        self.send("TransformControlsDragEndMessage", name=name, owner="")

    def click(self, uuid: str) -> None:
        self.send("GuiUpdateMessage", uuid=uuid, updates={"value": True})

    def set_value(self, uuid: str, value) -> None:
        self.send("GuiUpdateMessage", uuid=uuid, updates={"value": value})

    def read_scene(self, done: Callable[[Nodes], bool], timeout: float = 10.0) -> Nodes:
        """The scene messages received until ``done(nodes)`` holds (or ``timeout`` s pass),
        decoded as the browser does (viser's frame: two sizes, zstd msgpack, buffers)."""
        nodes: Nodes = {}
        end = time.monotonic() + timeout
        while not done(nodes) and (left := end - time.monotonic()) > 0:
            try:
                frame = self.ws.recv(timeout=left)
            except TimeoutError:
                break
            size, packed = (int.from_bytes(frame[i : i + 8], "little") for i in (0, 8))
            inner = zstandard.ZstdDecompressor().decompress(
                frame[16 : 16 + packed], max_output_size=size
            )
            for message in msgspec.msgpack.decode(inner)["messages"]:
                if "name" in message:
                    nodes.setdefault(message["name"], []).append(message)
        return nodes

    def close(self) -> None:
        self.ws.close()


def wait_for(predicate, timeout: float = 10.0) -> bool:
    """Poll ``predicate`` until it holds or ``timeout`` seconds pass."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.01)
    return predicate()
