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
import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from pbd import geometry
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
    """What a stream source received and why it dropped what it dropped."""

    received: int = 0
    malformed: int = 0
    out_of_order: int = 0
    last_error: str = ""
    senders: set[str] = field(default_factory=set)


class StreamInbox:
    """Datagrams/messages in (any thread), the newest sample out (the consumer's thread).

    The buttons of every message since the last read are merged into the
    sample returned (a press is never lost to a newer pose). Messages whose
    ``stamp`` is not newer than the last accepted one are dropped (UDP may
    reorder; a reconnecting client may resend); malformed ones are counted
    and logged, never raised: a bad packet must not stop the robot's safety
    logic, which sees it as silence.
    """

    def __init__(self, name: str) -> None:
        self.name = name
        self.stats = StreamStats()
        self._lock = threading.Lock()
        self._latest: TeleopSample | None = None
        self._buttons: set[str] = set()
        self._last_stamp = -math.inf

    def put(self, data: bytes, sender: str) -> None:
        try:
            sample = parse_stream_message(data)
        except InputError as exc:
            with self._lock:
                self.stats.received += 1
                self.stats.malformed += 1
                self.stats.last_error = str(exc)
            log.warning("%s teleop from %s: %s", self.name, sender, exc)
            return
        with self._lock:
            self.stats.received += 1
            if sample.stamp <= self._last_stamp:
                self.stats.out_of_order += 1
                return
            self._last_stamp = sample.stamp
            self.stats.senders.add(sender)
            self._buttons |= sample.buttons
            self._latest = sample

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


class UdpPoseSource:
    """Pose stream over UDP (XR headsets, handheld trackers): one JSON sample per datagram.

    Non-blocking: ``read()`` drains the socket into a :class:`StreamInbox`
    and returns its newest sample.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 0) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, port))
        self.sock.setblocking(False)
        self.address: tuple[str, int] = self.sock.getsockname()
        self.inbox = StreamInbox("udp")

    @property
    def stats(self) -> StreamStats:
        return self.inbox.stats

    @classmethod
    def from_url(cls, url: str) -> UdpPoseSource:
        """``udp://HOST:PORT`` (the address to listen on)."""
        return cls(*_host_port(url, "udp"))

    def read(self) -> TeleopSample | None:
        while True:
            try:
                data, sender = self.sock.recvfrom(65536)
            except (BlockingIOError, InterruptedError):
                break
            self.inbox.put(data, f"{sender[0]}:{sender[1]}")
        return self.inbox.read()

    def close(self) -> None:
        self.sock.close()


class WebSocketPoseSource:
    """Pose stream over WebSocket (browser-based XR, WebXR): one JSON sample per message.

    Serves ``ws://HOST:PORT`` on a background thread (``websockets``' threaded
    server); every text or binary message of every client goes into one
    :class:`StreamInbox`.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 0) -> None:
        from websockets.sync.server import serve

        self.inbox = StreamInbox("websocket")
        self.server = serve(self._handle, host, port)
        self.address: tuple[str, int] = self.server.socket.getsockname()[:2]
        self._thread = threading.Thread(
            target=self.server.serve_forever, name="teleop-websocket", daemon=True
        )
        self._thread.start()

    @property
    def stats(self) -> StreamStats:
        return self.inbox.stats

    @classmethod
    def from_url(cls, url: str) -> WebSocketPoseSource:
        """``ws://HOST:PORT`` (the address to listen on)."""
        return cls(*_host_port(url, "ws"))

    def _handle(self, connection) -> None:
        peer = connection.remote_address
        sender = f"{peer[0]}:{peer[1]}" if peer else "websocket"
        for message in connection:
            self.inbox.put(message.encode() if isinstance(message, str) else message, sender)

    def read(self) -> TeleopSample | None:
        return self.inbox.read()

    def close(self) -> None:
        self.server.shutdown()
        self._thread.join(2.0)


def stream_message(pose: Matrix, engaged: bool, stamp: float, buttons: Iterable[str] = ()) -> bytes:
    """Encode one sample as the documented datagram (for senders, bridges and tests)."""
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
    return json.dumps(msg).encode("utf-8")
