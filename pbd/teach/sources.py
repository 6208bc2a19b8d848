"""Teleoperation input sources behind one interface: ``read() -> TeleopSample | None``.

Every device (scripted file, UDP or WebSocket pose stream from XR or other
handheld controllers, terminal keyboard, the viewer's gizmo) reports the
same thing: the controller's pose in *its own*
frame, the buttons pressed since the last read, the clutch state and a
stamp. ``read()`` returns ``None`` when nothing new arrived, so a consumer
polling faster than the device sees silence, which is what makes the input
timeout (-> hold) work the same way for every source.

Devices that report motion rather than a pose (the keyboard, ``delta`` lines
of a script) integrate it into a virtual controller pose here, so everything
downstream is relative-pose teleoperation.
"""

from __future__ import annotations

import itertools
import json
import logging
import math
import socket
import ssl
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from pbd import geometry
from pbd.auth import (
    MAX_MESSAGE_BYTES,
    AuthError,
    MessageSigner,
    MessageVerifier,
    SessionSecret,
    presented_token,
)
from pbd.geometry import Matrix

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TeleopSample:
    """One reading of an input device (same fields as ``pbd.view.teleop.TeleopSample``).

    ``pose`` is input_T_controller (4x4, the device's frame: the world for the
    viewer, the tracking frame of a headset for XR), ``buttons`` the buttons
    pressed since the previous reading, ``engaged`` the clutch, ``stamp`` the
    device's clock (s).
    """

    pose: Matrix
    buttons: frozenset[str]
    engaged: bool
    stamp: float


@runtime_checkable
class InputWaiter(Protocol):
    """A source a loop can wait on: its messages arrive on a thread of their own."""

    def wait_for_input(self, timeout_s: float) -> bool: ...


class TeleopSource(Protocol):
    """What the teleoperator needs from an input device."""

    def read(self) -> TeleopSample | None:
        """The newest sample since the last call, or None if nothing new arrived."""
        ...


class InputError(ValueError):
    """A malformed input message or script line (the message names where)."""


def apply_delta(pose: Matrix, translation, rotation_vector) -> Matrix:
    """``pose`` moved by a world-frame translation and rotated about its own origin.

    The rotation vector (axis * angle, rad) is expressed in the world frame, so
    "roll about x" means the world's x whatever the controller's attitude.
    """
    out = np.array(pose, dtype=float)
    out[:3, 3] += np.asarray(translation, dtype=float)
    rv = np.asarray(rotation_vector, dtype=float)
    angle = float(np.linalg.norm(rv))
    if angle > 0.0:
        out[:3, :3] = geometry.axis_angle(rv / angle, angle) @ out[:3, :3]
    return out


# ------------------------------------------------------------------ message parsing
def _vec(obj: object, keys: tuple[str, ...], where: str) -> list[float]:
    if not isinstance(obj, dict):
        raise InputError(f"{where}: expected an object with {', '.join(keys)}")
    out = []
    for k in keys:
        v = obj.get(k)
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise InputError(f"{where}.{k}: expected a finite number, found {v!r}")
        out.append(float(v))
    return out


def parse_pose(obj: object, where: str) -> Matrix:
    """A pose message ``{"position": {x,y,z}, "orientation": {x,y,z,w}}`` as 4x4."""
    if not isinstance(obj, dict):
        raise InputError(f"{where}: expected an object with position and orientation")
    p = _vec(obj.get("position"), ("x", "y", "z"), f"{where}.position")
    q = _vec(obj.get("orientation"), ("x", "y", "z", "w"), f"{where}.orientation")
    norm = math.sqrt(sum(c * c for c in q))
    if abs(norm - 1.0) > 1e-3:
        raise InputError(f"{where}.orientation: quaternion norm {norm:.6g}, expected 1")
    return geometry.transform(geometry.quat_to_matrix(*q), p)


def _buttons(obj: object, where: str) -> frozenset[str]:
    if obj is None:
        return frozenset()
    if not isinstance(obj, list) or not all(isinstance(b, str) for b in obj):
        raise InputError(f"{where}: expected a list of button names")
    return frozenset(obj)


def _bool(obj: object, where: str) -> bool:
    if not isinstance(obj, bool):
        raise InputError(f"{where}: expected true or false, found {obj!r}")
    return obj


@dataclass(frozen=True)
class ScriptLine:
    """One line of a teleoperation script."""

    t: float
    pose: Matrix | None
    delta: tuple[list[float], list[float]] | None
    engaged: bool | None
    buttons: frozenset[str]


def parse_script_line(text: str, where: str) -> ScriptLine:
    """``{"t": s, "pose"|"delta": ..., "clutch": bool, "buttons": [...]}`` (see docs/teach.md)."""
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{where}: not JSON ({exc.msg} at column {exc.colno})") from None
    if not isinstance(obj, dict):
        raise InputError(f"{where}: expected a JSON object")
    unknown = set(obj) - {"t", "pose", "delta", "clutch", "buttons"}
    if unknown:
        raise InputError(f"{where}: unknown field(s) {', '.join(sorted(unknown))}")
    t = obj.get("t")
    if isinstance(t, bool) or not isinstance(t, int | float) or not math.isfinite(t) or t < 0:
        raise InputError(f"{where}.t: expected a time >= 0 in seconds, found {t!r}")
    if "pose" in obj and "delta" in obj:
        raise InputError(f"{where}: give pose or delta, not both")
    pose = parse_pose(obj["pose"], f"{where}.pose") if "pose" in obj else None
    delta = None
    if "delta" in obj:
        d = obj["delta"]
        if not isinstance(d, dict):
            raise InputError(f"{where}.delta: expected an object with translation and rotation")
        zero = {"x": 0.0, "y": 0.0, "z": 0.0}
        delta = (
            _vec(d.get("translation", zero), ("x", "y", "z"), f"{where}.delta.translation"),
            _vec(d.get("rotation", zero), ("x", "y", "z"), f"{where}.delta.rotation"),
        )
    engaged = _bool(obj["clutch"], f"{where}.clutch") if "clutch" in obj else None
    return ScriptLine(float(t), pose, delta, engaged, _buttons(obj.get("buttons"), where))


def load_script(path: Path) -> list[ScriptLine]:
    """Every line of a script file (blank lines and ``#`` comments skipped), time-ordered."""
    lines = []
    for n, text in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if text.strip() and not text.lstrip().startswith("#"):
            lines.append(parse_script_line(text, f"{path}:{n}"))
    for prev, line in itertools.pairwise(lines):
        if line.t < prev.t:
            raise InputError(f"{path}: time goes backwards at t={line.t:g} s")
    return lines


class ScriptSource:
    """A scripted controller: timed poses/deltas, clutch and buttons from a file.

    ``clock`` is the consumer's time (the cell's simulated time in tests); the
    script's ``t`` counts from the first read. A gap in the script is a gap in
    the stream (the input timeout sees it). Lines that fall due between two
    reads are merged, except that a line with buttons ends the merge: a button
    is reported with the pose it was pressed at.
    """

    def __init__(self, lines: Iterable[ScriptLine], clock: Callable[[], float]) -> None:
        self.lines = list(lines)
        self._clock = clock
        self._next = 0
        self._t0: float | None = None
        self._pose = np.eye(4)
        self._engaged = False

    @classmethod
    def from_file(cls, path: Path, clock: Callable[[], float]) -> ScriptSource:
        return cls(load_script(path), clock)

    @property
    def finished(self) -> bool:
        """Whether every line has been read."""
        return self._next >= len(self.lines)

    @property
    def duration(self) -> float:
        return self.lines[-1].t if self.lines else 0.0

    def read(self) -> TeleopSample | None:
        now = self._clock()
        if self._t0 is None:
            self._t0 = now
        t = now - self._t0
        buttons: frozenset[str] = frozenset()
        stamp = None
        while self._next < len(self.lines) and self.lines[self._next].t <= t + 1e-9:
            line = self.lines[self._next]
            self._next += 1
            if line.pose is not None:
                self._pose = line.pose.copy()
            elif line.delta is not None:
                self._pose = apply_delta(self._pose, *line.delta)
            if line.engaged is not None:
                self._engaged = line.engaged
            stamp = line.t
            if line.buttons:
                buttons = line.buttons
                break
        if stamp is None:
            return None
        return TeleopSample(self._pose.copy(), buttons, self._engaged, stamp)


# ------------------------------------------------------------------ UDP / WebSocket streams
def parse_stream_message(data: bytes) -> TeleopSample:
    """One datagram: ``{"pose": ..., "buttons": [...], "engaged": bool, "stamp": s}``."""
    try:
        obj = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"message is not UTF-8 JSON: {exc}") from None
    if not isinstance(obj, dict):
        raise InputError("message: expected a JSON object")
    stamp = obj.get("stamp")
    if isinstance(stamp, bool) or not isinstance(stamp, int | float) or not math.isfinite(stamp):
        raise InputError(f"message.stamp: expected seconds, found {stamp!r}")
    return TeleopSample(
        parse_pose(obj.get("pose"), "message.pose"),
        _buttons(obj.get("buttons"), "message.buttons"),
        _bool(obj.get("engaged"), "message.engaged"),
        float(stamp),
    )


@dataclass
class StreamStats:
    """What a stream source received and why it dropped what it dropped.

    ``unauthenticated`` counts datagrams without a valid HMAC and WebSocket
    connections without the token; ``replayed`` signed datagrams whose sequence
    number was not fresh; ``out_of_order`` authentic samples whose stamp was not
    newer than the last accepted one.
    """

    received: int = 0
    malformed: int = 0
    unauthenticated: int = 0
    replayed: int = 0
    out_of_order: int = 0
    last_error: str = ""
    senders: set[str] = field(default_factory=set)

    @property
    def dropped(self) -> int:
        return self.malformed + self.unauthenticated + self.replayed + self.out_of_order

    def counts(self) -> dict[str, int]:
        """The counters by name (for the terminal, the JSON report and the recorder)."""
        names = ("received", "malformed", "unauthenticated", "replayed", "out_of_order")
        return {name: getattr(self, name) for name in names}

    def summary(self) -> str:
        """One line for the terminal: what arrived and what was dropped, by reason."""
        reasons = [f"{n} {k.replace('_', ' ')}" for k, n in self.counts().items()
                   if k != "received" and n]  # fmt: skip
        dropped = f"{self.dropped} dropped ({', '.join(reasons)})" if reasons else "none dropped"
        return f"{self.received} received, {dropped}"


MAX_LOGGED_SOURCES = 256
"""Sources whose first bad message is logged; a flood from spoofed addresses stays bounded."""


def _host_of(sender: str) -> str:
    return sender.rpartition(":")[0] or sender


class StreamInbox:
    """Datagrams/messages in (any thread), the newest sample out (the consumer's thread).

    The buttons of every message since the last read are merged into the
    sample returned (a press is never lost to a newer pose). Messages whose
    ``stamp`` is not newer than the last accepted one are dropped (UDP may
    reorder; a reconnecting client may resend). With a ``verifier`` every
    message must be a signed datagram (:mod:`pbd.auth`) first. Malformed,
    unauthenticated and replayed messages are counted and logged once per
    source host, never raised: a bad packet must not stop the robot's safety
    logic, which sees it as silence.
    """

    def __init__(self, name: str, verifier: MessageVerifier | None = None) -> None:
        self.name = name
        self.stats = StreamStats()
        self._verifier = verifier
        self._lock = threading.Lock()
        self._latest: TeleopSample | None = None
        self._buttons: set[str] = set()
        self._last_stamp = -math.inf
        self._logged: set[str] = set()
        self._handled = 0
        self._arrived = threading.Condition()

    def put(self, data: bytes, sender: str) -> None:
        self._put(data, sender)
        with self._arrived:
            self._handled += 1
            self._arrived.notify_all()

    def wait_for_input(self, timeout_s: float) -> bool:
        """Block until a sample is there to read (at once if one is), or ``timeout_s``:
        a paced loop waits for the stream as well as for the clock."""
        with self._arrived:
            return self._arrived.wait_for(lambda: self._latest is not None, timeout_s)

    def wait_handled(self, count: int, timeout_s: float) -> bool:
        """Block until ``count`` messages in all have been taken in (counted, and a good
        one readable), or ``timeout_s``: a consumer on a clock of its own (a replay, a
        test's relay) waits for the stream rather than polling it."""
        with self._arrived:
            return self._arrived.wait_for(lambda: self._handled >= count, timeout_s)

    def _put(self, data: bytes, sender: str) -> None:
        with self._lock:
            self.stats.received += 1
            try:
                payload = data if self._verifier is None else self._verifier.open(data)
            except AuthError as exc:
                self._drop(exc.kind, str(exc), sender)
                return
        try:
            sample = parse_stream_message(payload)
        except InputError as exc:
            with self._lock:
                self._drop("malformed", str(exc), sender)
            return
        with self._lock:
            if sample.stamp <= self._last_stamp:
                self.stats.out_of_order += 1
                return
            self._last_stamp = sample.stamp
            self.stats.senders.add(sender)
            self._buttons |= sample.buttons
            self._latest = sample

    def refuse(self, kind: str, reason: str, sender: str) -> None:
        """Count and log (once per source) something refused before any message (a connection)."""
        with self._lock:
            self.stats.received += 1
            self._drop(kind, reason, sender)

    def _drop(self, kind: str, reason: str, sender: str) -> None:
        """Count one dropped message (the lock is held); log the first one of each source."""
        setattr(self.stats, kind, getattr(self.stats, kind) + 1)
        self.stats.last_error = f"{kind} from {sender}: {reason}"
        host = _host_of(sender)
        if host in self._logged or len(self._logged) > MAX_LOGGED_SOURCES:
            return
        self._logged.add(host)
        if len(self._logged) > MAX_LOGGED_SOURCES:
            message = "bad messages from more than %d sources; no longer logged"
            log.warning("%s teleop: " + message, self.name, MAX_LOGGED_SOURCES)
        else:
            message = "%s message from %s (%s): ignored; further ones from %s are only counted"
            log.warning("%s teleop: " + message, self.name, kind, sender, reason, host)

    def read(self) -> TeleopSample | None:
        with self._lock:
            latest, self._latest = self._latest, None
            if latest is None:
                return None
            buttons, self._buttons = frozenset(self._buttons), set()
        return TeleopSample(latest.pose, buttons, latest.engaged, latest.stamp)


def _host_port(url: str, scheme: str) -> tuple[str, int]:
    prefix = f"{scheme}://"
    if not url.startswith(prefix):
        raise InputError(f"expected {prefix}HOST:PORT, found {url!r}")
    host, sep, port = url[len(prefix) :].rstrip("/").rpartition(":")
    if not sep or not port.isdigit():
        raise InputError(f"expected {prefix}HOST:PORT, found {url!r}")
    return host or "127.0.0.1", int(port)


UDP_BUDGET_PER_WINDOW = 200
UDP_BUDGET_WINDOW_S = 0.01
"""The receiving thread checks at most 200 datagrams per 10 ms (20 000/s, ~20 % of a core);
beyond that it sleeps out the window and the kernel drops what its buffer cannot hold."""


class InboxSource:
    """A teach source whose messages a network thread puts into its :class:`StreamInbox`:
    the engine reads, waits and counts through the inbox."""

    inbox: StreamInbox

    @property
    def stats(self) -> StreamStats:
        return self.inbox.stats

    def read(self) -> TeleopSample | None:
        return self.inbox.read()

    def wait_for_input(self, timeout_s: float) -> bool:
        return self.inbox.wait_for_input(timeout_s)


class UdpPoseSource(InboxSource):
    """Pose stream over UDP (XR headsets, handheld trackers): one JSON sample per datagram.

    With a ``secret`` every datagram must be signed (:func:`pbd.auth.sign`,
    :func:`stream_message` with a signer); without one (loopback only, see the
    CLI) plain JSON is taken. A background thread receives and checks the
    datagrams into a :class:`StreamInbox`, as the WebSocket server does, so
    ``read()`` costs the consumer the same few microseconds whatever arrives:
    a flood of bad datagrams is work for that thread (one size check and at
    most one HMAC per datagram, at most :data:`UDP_BUDGET_PER_WINDOW` per
    :data:`UDP_BUDGET_WINDOW_S`; the kernel drops the excess), never for the
    tick that reads the input. A flood beyond the budget also crowds out the
    paired sender's datagrams: the robot then holds (deadman), it never moves.
    """

    def __init__(
        self, host: str = "127.0.0.1", port: int = 0, *, secret: SessionSecret | None = None
    ) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, port))
        self.sock.settimeout(0.05)  # how soon close() is noticed
        self.address: tuple[str, int] = self.sock.getsockname()
        self.authenticated = secret is not None
        self.inbox = StreamInbox("udp", MessageVerifier(secret) if secret is not None else None)
        self._closed = threading.Event()
        self._thread = threading.Thread(target=self._receive, name="teleop-udp", daemon=True)
        self._thread.start()

    @classmethod
    def from_url(cls, url: str, *, secret: SessionSecret | None = None) -> UdpPoseSource:
        """``udp://HOST:PORT`` (the address to listen on)."""
        return cls(*_host_port(url, "udp"), secret=secret)

    def _receive(self) -> None:
        put, recvfrom, size = self.inbox.put, self.sock.recvfrom, MAX_MESSAGE_BYTES + 1
        window_end, budget = 0.0, 0
        while not self._closed.is_set():
            try:
                data, sender = recvfrom(size)
            except TimeoutError:
                continue
            except OSError:  # closed under us
                return
            put(data, f"{sender[0]}:{sender[1]}")
            now = time.monotonic()
            if now >= window_end:
                window_end, budget = now + UDP_BUDGET_WINDOW_S, UDP_BUDGET_PER_WINDOW
            budget -= 1
            if budget <= 0:
                time.sleep(max(0.0, window_end - now))

    def close(self) -> None:
        self._closed.set()
        self._thread.join(2.0)
        self.sock.close()


CLOSE_UNAUTHENTICATED = 1008
"""WebSocket close code "policy violation": sent with :data:`CLOSE_REASON`."""
CLOSE_REASON = "pbd: pairing token missing or wrong (connect with ?token=CODE)"


def tls_context(cert: Path, key: Path) -> ssl.SSLContext:
    """A server TLS context for ``wss://`` (raises OSError / ssl.SSLError on bad files)."""
    context = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
    context.minimum_version = ssl.TLSVersion.TLSv1_2
    # No TLS 1.3 session tickets: the server wrote them after the handshake while its
    # reader thread waited on the same socket, and the client's upgrade request then
    # went unread (measured: 2 of 300 loopback handshakes hung until the client gave
    # up; none in 300 without tickets). A pose stream opens one connection a session,
    # so it never resumes with a ticket anyway.
    context.num_tickets = 0
    context.load_cert_chain(cert, key)
    return context


class WebSocketPoseSource(InboxSource):
    """Pose stream over WebSocket (browser-based XR, WebXR): one JSON sample per message.

    Serves ``ws://HOST:PORT`` (``wss://`` with an ``ssl_context``) on a
    background thread (``websockets``' threaded server); every text or
    binary message of every client goes into one :class:`StreamInbox`. With
    a ``secret`` a client presents the token at connect (``?token=`` or
    ``Authorization: Bearer``); one that does not is closed at once with
    :data:`CLOSE_UNAUTHENTICATED` and :data:`CLOSE_REASON`, before any of its
    messages is read. Messages longer than ``MAX_MESSAGE_BYTES`` close the
    connection (1009).
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 0,
        *,
        secret: SessionSecret | None = None,
        ssl_context: ssl.SSLContext | None = None,
    ) -> None:
        from websockets.sync.server import serve

        self.secret = secret
        self.authenticated = secret is not None
        self.inbox = StreamInbox("websocket")
        self.server = serve(self._handle, host, port, ssl=ssl_context, max_size=MAX_MESSAGE_BYTES)
        self.address: tuple[str, int] = self.server.socket.getsockname()[:2]
        self.scheme = "wss" if ssl_context is not None else "ws"
        self._thread = threading.Thread(
            target=self.server.serve_forever, name="teleop-websocket", daemon=True
        )
        self._thread.start()

    @classmethod
    def from_url(
        cls,
        url: str,
        *,
        secret: SessionSecret | None = None,
        ssl_context: ssl.SSLContext | None = None,
    ) -> WebSocketPoseSource:
        """``ws://HOST:PORT``, or ``wss://HOST:PORT`` with a TLS context (where to listen)."""
        scheme = "wss" if url.startswith("wss://") else "ws"
        if (scheme == "wss") != (ssl_context is not None):
            raise InputError(
                "wss:// needs a certificate and key" if scheme == "wss"
                else "a certificate is given: listen on wss://HOST:PORT"
            )  # fmt: skip
        return cls(*_host_port(url, scheme), secret=secret, ssl_context=ssl_context)

    def _handle(self, connection) -> None:
        from websockets.exceptions import ConnectionClosed

        peer = connection.remote_address
        sender = f"{peer[0]}:{peer[1]}" if peer else "websocket"
        request = connection.request
        if self.secret is not None and not self.secret.matches(
            presented_token(request.path, request.headers) if request is not None else None
        ):
            self.inbox.refuse("unauthenticated", "connection without the pairing token", sender)
            connection.close(CLOSE_UNAUTHENTICATED, CLOSE_REASON)
            return
        try:
            for message in connection:
                self.inbox.put(message.encode() if isinstance(message, str) else message, sender)
        except ConnectionClosed:  # e.g. a message over the size limit (1009)
            pass

    def close(self) -> None:
        self.server.shutdown()
        self._thread.join(2.0)


def stream_message(
    pose: Matrix,
    engaged: bool,
    stamp: float,
    buttons: Iterable[str] = (),
    *,
    signer: MessageSigner | None = None,
) -> bytes:
    """Encode one sample as the documented message (for senders, bridges and tests).

    With a ``signer`` (:class:`pbd.auth.MessageSigner` of the session's secret)
    the message is a signed datagram, as a ``udp://`` source with a secret
    requires; WebSocket clients send the plain message over an authenticated
    connection.
    """
    x, y, z, w = geometry.matrix_to_quat(pose[:3, :3])
    p = pose[:3, 3]
    msg = {
        "pose": {
            "position": {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])},
            "orientation": {"x": x, "y": y, "z": z, "w": w},
        },
        "buttons": sorted(buttons),
        "engaged": bool(engaged),
        "stamp": float(stamp),
    }
    payload = json.dumps(msg).encode("utf-8")
    return payload if signer is None else signer.sign(payload)
