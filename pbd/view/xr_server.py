"""The XR page's server: HTTPS for the page, a WebSocket for the controllers and the twin.

One port, one TLS context (WebXR needs a secure context): ``GET /`` and the page's
files over HTTPS (:class:`pbd.view.xr_assets.PageFiles`), and ``/stream`` upgraded
to a WebSocket. On that socket the page sends the pose stream of ``pbd teach
--input ws://`` unchanged (``{"pose", "buttons", "engaged", "stamp"}``, one JSON
text per XR frame; docs/protocols.md) and receives the twin (:mod:`pbd.view.xr_twin`:
a ``scene`` message at connect, then ``state`` messages and binary point clouds).

Pairing fails closed, as for every networked input: with a ``secret``, a socket
that does not present the token (``?token=`` or ``Authorization: Bearer``) is
closed at once with 1008 before any of its messages is read, so a page without the
token neither moves the robot nor sees the cell. Without a secret (loopback, no
token file) every local page is let in, as for ``ws://``.

Threading: websockets' threaded server runs one thread per connection (its
messages go to ``on_message`` in order) and each connection has a sender thread
that sends the newest state and cloud, dropping older ones it had no time for, so
a slow headset never queues stale twins nor slows the caller of :meth:`publish_state`.
"""

from __future__ import annotations

import json
import logging
import ssl
import threading
from collections.abc import Callable
from typing import Any

from websockets.datastructures import Headers
from websockets.http11 import Request, Response

from pbd.auth import MAX_MESSAGE_BYTES, SessionSecret, presented_token
from pbd.view.server import QuietHandshakes
from pbd.view.xr_assets import PageFiles

log = logging.getLogger(__name__)

STREAM_PATH = "/stream"
CLOSE_UNAUTHENTICATED = 1008
CLOSE_REASON = "pbd: pairing token missing or wrong (open the page with ?token=CODE)"

MessageHandler = Callable[[bytes, str], None]
"""(message, sender ``host:port``): a pose-stream message from a paired page."""
RefusalHandler = Callable[[str, str, str], None]
"""(kind, reason, sender): a connection refused before any message was read."""


class _Outbox:
    """The newest state and cloud, versioned; senders wait for a newer one."""

    def __init__(self) -> None:
        self.changed = threading.Condition()
        self.state: str | None = None
        self.cloud: bytes | None = None
        self.version = 0
        self.closed = False

    def put(self, *, state: str | None = None, cloud: bytes | None = None) -> None:
        with self.changed:
            if state is not None:
                self.state = state
            if cloud is not None:
                self.cloud = cloud
            self.version += 1
            self.changed.notify_all()


class XrServer:
    """Serves the page, takes its pose stream, pushes it the twin (started at construction)."""

    def __init__(
        self,
        files: PageFiles,
        scene: dict[str, Any],
        *,
        ssl_context: ssl.SSLContext,
        host: str = "127.0.0.1",
        port: int = 0,
        secret: SessionSecret | None = None,
        on_message: MessageHandler | None = None,
        on_refused: RefusalHandler | None = None,
    ) -> None:
        """``on_message`` None: a watch-only page (``pbd view --xr``); its controllers'
        messages are counted in :attr:`ignored` and move nothing."""
        from websockets.sync.server import serve

        self.files = files
        self.secret = secret
        self.on_message = on_message
        self.on_refused = on_refused
        self.refused = 0
        self.ignored = 0
        self.clouds_sent = 0
        self._scene = json.dumps(scene)
        self._outbox = _Outbox()
        handshakes = logging.getLogger("websockets.server")
        if not any(isinstance(f, QuietHandshakes) for f in handshakes.filters):
            handshakes.addFilter(QuietHandshakes())
        self.server = serve(
            self._handle,
            host,
            port,
            ssl=ssl_context,
            process_request=self._http,
            max_size=MAX_MESSAGE_BYTES,
            compression=None,  # clouds are float noise; deflate costs more than it saves
        )
        self.address: tuple[str, int] = self.server.socket.getsockname()[:2]
        self._thread = threading.Thread(
            target=self.server.serve_forever, name="xr-page", daemon=True
        )
        self._thread.start()

    @property
    def port(self) -> int:
        return self.address[1]

    def url(self, host: str | None = None) -> str:
        """The page's address (``host``: the name others reach this machine by)."""
        name = host or self.address[0]
        return f"https://{f'[{name}]' if ':' in name else name}:{self.port}/"

    # ------------------------------------------------------------------ twin out
    def publish_state(self, state: dict[str, Any]) -> None:
        """The twin's newest state, to every connected page (older unsent ones dropped)."""
        self._outbox.put(state=json.dumps(state, separators=(",", ":")))

    def publish_cloud(self, cloud: bytes) -> None:
        """The newest point cloud (:func:`pbd.view.xr_twin.encode_cloud`), to every page."""
        self._outbox.put(cloud=cloud)

    # ------------------------------------------------------------------ HTTP
    def _http(self, connection: Any, request: Request) -> Response | None:
        path = request.path.split("?", 1)[0]
        if path == STREAM_PATH and request.headers.get("Upgrade", "").lower() == "websocket":
            return None
        asset = self.files.get(request.path)
        if asset is None:
            return connection.respond(404, f"{path}: not found\n")
        headers = Headers(
            [
                ("Content-Type", asset.content_type),
                ("Content-Length", str(len(asset.body))),
                ("Cache-Control", "max-age=3600" if asset.cacheable else "no-store"),
                ("X-Content-Type-Options", "nosniff"),
                ("Connection", "close"),
            ]
        )
        return Response(200, "OK", headers, asset.body)

    # ------------------------------------------------------------------ WebSocket
    def _handle(self, connection: Any) -> None:
        from websockets.exceptions import ConnectionClosed

        peer = connection.remote_address
        sender = f"{peer[0]}:{peer[1]}" if peer else "xr"
        request = connection.request
        if self.secret is not None and not self.secret.matches(
            presented_token(request.path, request.headers) if request is not None else None
        ):
            self.refused += 1
            if self.on_refused is not None:
                self.on_refused("unauthenticated", "page without the pairing token", sender)
            connection.close(CLOSE_UNAUTHENTICATED, CLOSE_REASON)
            return
        try:
            connection.send(self._scene)
        except ConnectionClosed:
            return
        pusher = threading.Thread(
            target=self._push, args=(connection,), name="xr-push", daemon=True
        )
        pusher.start()
        try:
            for message in connection:
                data = message.encode() if isinstance(message, str) else message
                if self.on_message is None:
                    self.ignored += 1
                else:
                    self.on_message(data, sender)
        except ConnectionClosed:
            pass
        finally:
            with self._outbox.changed:
                self._outbox.changed.notify_all()
            pusher.join(2.0)

    def _push(self, connection: Any) -> None:
        """Send each newer state and cloud until the connection or the server closes."""
        from websockets.exceptions import ConnectionClosed
        from websockets.protocol import State

        box, seen_state, seen_cloud = self._outbox, None, None
        version = [-1]

        def ready() -> bool:
            return box.version != version[0] or box.closed or connection.state != State.OPEN

        while True:
            with box.changed:
                box.changed.wait_for(ready)
                if box.closed or connection.state != State.OPEN:
                    return
                version[0], state, cloud = box.version, box.state, box.cloud
            try:
                if state is not None and state is not seen_state:
                    connection.send(state)
                    seen_state = state
                if cloud is not None and cloud is not seen_cloud:
                    connection.send(cloud)
                    seen_cloud = cloud
                    self.clouds_sent += 1
            except ConnectionClosed:
                return

    def close(self) -> None:
        """Stop serving and end every connection (idempotent)."""
        with self._outbox.changed:
            self._outbox.closed = True
            self._outbox.changed.notify_all()
        self.server.shutdown()
        self._thread.join(2.0)
