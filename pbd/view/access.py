"""Who may act from a browser: viewing is open, acting needs the session's pairing token.

A viewer bound beyond loopback (or given a token) holds a
:class:`pbd.auth.SessionSecret`. A browser is *paired* when it connects
through the tokenised URL (:func:`pairing_url`: the token rides in the
websocket address the viser client opens) or when the person types the
pairing code into the "Pairing" panel that only unpaired browsers see.
Every control that moves the robot or changes a file (the controller gizmo,
the clutch, its buttons, the frame editor's frame choice, gizmo and save,
and any run control added later) asks :meth:`ViewerAccess.allows` with the
event's client id and does nothing for an unpaired browser but revert the
widget: the check is on the server, so a client speaking viser's protocol
by hand is refused the same way as the page. A refusal is counted and logged
once per browser, never raised.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass
from typing import Any
from urllib.parse import parse_qs, quote, urlsplit

import viser

from pbd.auth import SessionSecret

log = logging.getLogger(__name__)


def pairing_url(page_url: str, secret: SessionSecret) -> str:
    """The page URL that pairs the browser opening it (viser's ``?websocket=`` parameter)."""
    parts = urlsplit(page_url)
    scheme = "wss" if parts.scheme == "https" else "ws"
    socket_url = f"{scheme}://{parts.netloc}/?token={secret.token}"
    return f"{parts.scheme}://{parts.netloc}/?websocket={quote(socket_url, safe='')}"


def _request_token(server: viser.ViserServer, client_id: int) -> str | None:
    """The ``token`` query parameter of the client's websocket request, if viser exposes it.

    viser keeps each client's websocket connection (``websockets``' object,
    whose ``request.path`` is the address the page opened) in a private map;
    when a viser release drops it this returns None and the pairing panel is
    the only way in (closed, not open).
    """
    connections = getattr(getattr(server, "_websock_server", None), "_live_connections", {})
    request = getattr(connections.get(client_id), "request", None)
    if request is None:
        return None
    tokens = parse_qs(urlsplit(request.path).query).get("token")
    return tokens[0] if tokens else None


@dataclass(frozen=True)
class PairingPanel:
    """The GUI an unpaired browser sees (its own, not shared): a note, the code field, a button."""

    folder: Any
    note: Any
    code: Any
    button: Any


class ViewerAccess:
    """Paired browsers (by viser client id); ``secret`` None lets every browser act."""

    def __init__(self, secret: SessionSecret | None) -> None:
        self.secret = secret
        self.refused = 0
        """Actions refused to unpaired browsers (the viewer's share of the session stats)."""
        self.panels: dict[int, PairingPanel] = {}
        """The pairing panel of each connected, unpaired browser (by client id)."""
        self._paired: set[int] = set()
        self._logged: set[int] = set()
        self._lock = threading.Lock()

    @property
    def required(self) -> bool:
        return self.secret is not None

    @property
    def paired(self) -> frozenset[int]:
        """The client ids of the paired browsers now."""
        with self._lock:
            return frozenset(self._paired)

    def attach(self, server: viser.ViserServer) -> None:
        """Pair browsers as they connect (a pairing panel for those without the token)."""
        if self.secret is None:
            return
        server.on_client_connect(lambda client: self._connected(server, client))
        server.on_client_disconnect(self._disconnected)

    def allows(self, client_id: int | None) -> bool:
        """Whether the client may act (``None``: the server itself, e.g. ``set_engaged``)."""
        if self.secret is None or client_id is None:
            return True
        with self._lock:
            return client_id in self._paired

    def refuse(self, client_id: int | None, action: str) -> None:
        """Count a refused action; log the first one of each browser."""
        with self._lock:
            self.refused += 1
            first = client_id not in self._logged
            self._logged.add(client_id)  # type: ignore[arg-type]
        if first:
            log.warning("viewer: %s from browser %s refused: not paired (further refusals "
                        "are only counted)", action, client_id)  # fmt: skip

    def pair(self, client_id: int, presented: str | None) -> bool:
        """Pair the client if ``presented`` is the token; True if it is (now) paired."""
        if self.secret is None:
            return True
        if not self.secret.matches(presented):
            return False
        with self._lock:
            self._paired.add(client_id)
        log.info("viewer: browser %s paired", client_id)
        return True

    # -- internals ------------------------------------------------------------------
    def _connected(self, server: viser.ViserServer, client: viser.ClientHandle) -> None:
        if self.pair(client.client_id, _request_token(server, client.client_id)):
            return
        folder = client.gui.add_folder("Pairing")
        with folder:
            note = client.gui.add_markdown(
                "🔒 **View only.** Driving the robot and editing frames need the pairing "
                "code shown in the terminal that started this viewer."
            )
            code = client.gui.add_text("Pairing code", initial_value="")
            button = client.gui.add_button("Pair this browser")
        panel = PairingPanel(folder, note, code, button)

        def submit(_event: object) -> None:
            if self.pair(client.client_id, code.value):
                with self._lock:
                    self.panels.pop(client.client_id, None)
                folder.remove()
            else:
                code.value = ""
                note.content = "🔒 **Wrong pairing code.** View only."

        button.on_click(submit)
        with self._lock:
            self.panels[client.client_id] = panel

    def _disconnected(self, client: viser.ClientHandle) -> None:
        with self._lock:
            self._paired.discard(client.client_id)
            self._logged.discard(client.client_id)
            self.panels.pop(client.client_id, None)
