"""The connection machinery shared by the tactile and haptic drivers.

A :class:`DeviceSession` owns one link and two threads:

* the *reader* reads bytes, decodes frames, completes pending requests (by
  echoed sequence number) and hands every other message to the driver;
* the *supervisor* watches for a stall (no valid frame within
  ``stall_timeout_s``), and on a lost link or a long stall closes the link,
  reopens the URL with backoff and reruns the driver's handshake.

The state machine is ``connecting → ok ⇄ stalled``, ``→ disconnected →
connecting`` on a lost link, ``fault`` when the driver says so and
``closed`` at the end. Drivers stay small: they supply a handshake and a
message handler, nothing about threads or reconnection.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

from pbd.devices.errors import DeviceDisconnected, DeviceError, DeviceTimeout
from pbd.devices.link import SerialLink, open_device
from pbd.devices.protocol import Ack, FrameDecoder, Message, MsgType, ProtocolError, Status
from pbd.devices.protocol import encode_frame as _encode_frame

log = logging.getLogger(__name__)

Clock = Callable[[], float]


class DeviceState(str, Enum):
    """Health of a device connection, as drivers report it."""

    CONNECTING = "connecting"
    OK = "ok"
    STALLED = "stalled"
    FAULT = "fault"
    DISCONNECTED = "disconnected"
    CLOSED = "closed"


_RECOVERABLE = frozenset({DeviceState.CONNECTING, DeviceState.STALLED, DeviceState.FAULT})


@dataclass
class _Pending:
    expect: frozenset[int]
    sent_at: float
    event: threading.Event
    reply: Message | None = None
    received_at: float = 0.0
    on_reply: Callable[[Message, float, float], None] | None = None


@dataclass(frozen=True)
class Reply:
    """A device's answer to a request, with host send/receive times."""

    message: Message
    sent_at: float
    received_at: float

    @property
    def latency_s(self) -> float:
        """Host-measured call-to-reply time."""
        return self.received_at - self.sent_at


class DeviceSession:
    """Link, reader thread, request/reply matching, stall watchdog and reconnection."""

    def __init__(
        self,
        url: str,
        *,
        on_message: Callable[[Message, float], None],
        handshake: Callable[[DeviceSession], None],
        on_state: Callable[[DeviceState, str], None] | None = None,
        opener: Callable[[str], SerialLink] = open_device,
        clock: Clock = time.monotonic,
        stall_timeout_s: float | None = None,
        reconnect: bool = True,
        reconnect_after_s: float = 1.0,
        request_timeout_s: float = 0.5,
        name: str = "device",
    ) -> None:
        self.url = url
        self.decoder = FrameDecoder()
        self.reconnects = 0
        self.stalls = 0
        self.last_frame_at: float | None = None
        self._on_message = on_message
        self._handshake = handshake
        self._on_state = on_state
        self._opener = opener
        self._clock = clock
        self._stall_timeout = stall_timeout_s
        self._reconnect = reconnect
        self._reconnect_after = reconnect_after_s
        self._request_timeout = request_timeout_s
        self._name = name
        self._link: SerialLink | None = None
        self._write_lock = threading.Lock()
        self._pending: dict[int, _Pending] = {}
        self._pending_lock = threading.Lock()
        self._seq = 0
        self._state = DeviceState.CONNECTING
        self._reason = ""
        self._state_lock = threading.Lock()
        self._stop = threading.Event()
        self._lost = threading.Event()
        self._reader: threading.Thread | None = None
        self._supervisor: threading.Thread | None = None
        self._generation = 0

    # --- lifecycle -------------------------------------------------------------------------

    def start(self) -> None:
        """Open the link and run the handshake; raises if the device is not there."""
        self._connect()
        self._supervisor = threading.Thread(
            target=self._supervise, name=f"{self._name}-supervisor", daemon=True
        )
        self._supervisor.start()

    def close(self) -> None:
        """Stop the threads and close the link (idempotent)."""
        self._stop.set()
        self._lost.set()
        for thread in (self._supervisor, self._reader):
            if thread is not None and thread is not threading.current_thread():
                thread.join(timeout=2.0)
        if self._link is not None:
            self._link.close()
        self._fail_pending()
        self._set_state(DeviceState.CLOSED, "closed by the host")

    @property
    def state(self) -> DeviceState:
        """Current state."""
        return self._state

    @property
    def reason(self) -> str:
        """Why the session is in its current state."""
        return self._reason

    def set_fault(self, reason: str) -> None:
        """Enter the fault state (the driver saw a device fault)."""
        self._set_state(DeviceState.FAULT, reason)

    def mark_ok(self) -> None:
        """Leave connecting/stalled/fault: the driver saw healthy data."""
        if self._state in _RECOVERABLE:
            self._set_state(DeviceState.OK, "", only_from=_RECOVERABLE)

    # --- requests --------------------------------------------------------------------------

    def next_seq(self) -> int:
        """A fresh host sequence number (never 0, which marks unsolicited messages)."""
        with self._pending_lock:
            self._seq = self._seq % 0xFFFFFFFF + 1
            return self._seq

    def request(
        self,
        msg_type: int,
        body: bytes = b"",
        expect: tuple[int, ...] = (MsgType.ACK,),
        timeout_s: float | None = None,
        retries: int = 0,
    ) -> Reply:
        """Send a command and wait for the reply that echoes its sequence number.

        A NACK (an ACK whose status is not OK) raises :class:`DeviceError`; no
        answer within the timeout raises :class:`DeviceTimeout` after ``retries``
        further attempts.
        """
        timeout = self._request_timeout if timeout_s is None else timeout_s
        for attempt in range(retries + 1):
            pending, seq = self._send(msg_type, body, expect)
            if pending.event.wait(timeout) and pending.reply is not None:
                reply = Reply(pending.reply, pending.sent_at, pending.received_at)
                _raise_on_nack(msg_type, reply.message)
                return reply
            with self._pending_lock:
                self._pending.pop(seq, None)
            if self._stop.is_set():
                raise DeviceDisconnected(f"{self.url}: session closed")
            log.debug("%s: no reply to 0x%02x (attempt %d)", self.url, msg_type, attempt + 1)
        raise DeviceTimeout(f"{self.url}: no reply to command 0x{msg_type:02x} in {timeout:.3f} s")

    def send(
        self,
        msg_type: int,
        body: bytes,
        on_reply: Callable[[Message, float, float], None],
        expire_s: float = 1.0,
    ) -> int:
        """Send without waiting; ``on_reply(msg, sent_at, received_at)`` runs on the reader.

        Entries older than ``expire_s`` are forgotten, so a lost ACK costs no memory.
        """
        self._expire(expire_s)
        _, seq = self._send(msg_type, body, (MsgType.ACK,), on_reply)
        return seq

    def _send(self, msg_type, body, expect, on_reply=None) -> tuple[_Pending, int]:
        seq = self.next_seq()
        frame = _encode_frame(msg_type, seq, 0, body)
        pending = _Pending(frozenset(expect), 0.0, threading.Event(), on_reply=on_reply)
        with self._pending_lock:
            self._pending[seq] = pending
        link = self._link
        if link is None:
            with self._pending_lock:
                self._pending.pop(seq, None)
            raise DeviceDisconnected(f"{self.url}: not connected")
        with self._write_lock:
            pending.sent_at = self._clock()
            try:
                link.write(frame)
            except DeviceDisconnected:
                with self._pending_lock:
                    self._pending.pop(seq, None)
                self._lost.set()
                raise
        return pending, seq

    def _expire(self, age_s: float) -> None:
        now = self._clock()
        with self._pending_lock:
            old = [
                s
                for s, p in self._pending.items()
                if p.on_reply is not None and now - p.sent_at > age_s
            ]
            for seq in old:
                del self._pending[seq]

    def _fail_pending(self) -> None:
        with self._pending_lock:
            pending = list(self._pending.values())
            self._pending.clear()
        for p in pending:
            p.event.set()

    # --- threads ---------------------------------------------------------------------------

    def _connect(self) -> None:
        self._set_state(DeviceState.CONNECTING, f"opening {self.url}")
        link = self._opener(self.url)
        self._link = link
        self._lost.clear()
        self._generation += 1
        self.last_frame_at = None
        self._reader = threading.Thread(
            target=self._read_loop,
            args=(link, self._generation),
            name=f"{self._name}-reader",
            daemon=True,
        )
        self._reader.start()
        try:
            self._handshake(self)
        except DeviceError:
            self._lost.set()
            link.close()
            self._reader.join(timeout=2.0)
            raise

    def _read_loop(self, link: SerialLink, generation: int) -> None:
        decoder = self.decoder
        while not self._stop.is_set() and generation == self._generation:
            try:
                data = link.read_some(0.05)
            except DeviceDisconnected as exc:
                if not self._stop.is_set():
                    self._set_state(DeviceState.DISCONNECTED, str(exc))
                    self._lost.set()
                return
            if not data:
                continue
            now = self._clock()
            for msg in decoder.feed(data):
                self.last_frame_at = now
                self._dispatch(msg, now)

    def _dispatch(self, msg: Message, now: float) -> None:
        pending = None
        if msg.seq:
            with self._pending_lock:
                candidate = self._pending.get(msg.seq)
                if candidate is not None and msg.type in candidate.expect | {MsgType.ACK}:
                    pending = self._pending.pop(msg.seq)
        if pending is None:
            try:
                self._on_message(msg, now)
            except ProtocolError as exc:
                log.warning("%s: bad message 0x%02x: %s", self.url, msg.type, exc)
            return
        pending.reply = msg
        pending.received_at = now
        if pending.on_reply is not None:
            pending.on_reply(msg, pending.sent_at, now)
        pending.event.set()

    def _supervise(self) -> None:
        # A quarter of the stall timeout keeps detection within 25 % of it, at most 10 Hz
        # of wake-ups on a link whose stalls are long (a simulated idle link: an hour).
        period = 0.1 if self._stall_timeout is None else min(0.1, self._stall_timeout / 4)
        stalled_since: float | None = None
        while not self._stop.is_set():
            lost = self._lost.wait(period)
            if self._stop.is_set():
                return
            now = self._clock()
            if not lost and self._stall_timeout is not None and self.last_frame_at is not None:
                silent = now - self.last_frame_at
                if silent > self._stall_timeout:
                    if self._state == DeviceState.OK:
                        self.stalls += 1
                        stalled_since = now
                        self._set_state(DeviceState.STALLED, f"no frame for {silent * 1e3:.0f} ms")
                    if (
                        self._reconnect
                        and stalled_since is not None
                        and now - stalled_since > self._reconnect_after
                    ):
                        lost = True
                else:
                    stalled_since = None
            if lost and self._reconnect:
                self._reopen()
                stalled_since = None
            elif lost:
                return

    def _reopen(self) -> None:
        if self._link is not None:
            self._link.close()
        self._generation += 1
        if self._reader is not None:
            self._reader.join(timeout=2.0)
        self._fail_pending()
        self._set_state(DeviceState.DISCONNECTED, f"reconnecting to {self.url}")
        delay = 0.02
        while not self._stop.is_set():
            try:
                self._connect()
            except DeviceError as exc:
                log.info("%s: reconnect failed: %s", self.url, exc)
                self._set_state(DeviceState.DISCONNECTED, str(exc))
                self._stop.wait(delay)
                delay = min(delay * 2, 1.0)
                continue
            self.reconnects += 1
            log.info("%s: reconnected", self.url)
            return

    def _set_state(
        self, state: DeviceState, reason: str, only_from: frozenset[DeviceState] | None = None
    ) -> None:
        with self._state_lock:
            if state == self._state and reason == self._reason:
                return
            if self._state == DeviceState.CLOSED:
                return
            if only_from is not None and self._state not in only_from:
                return
            self._state, self._reason = state, reason
        if self._on_state is not None:
            try:
                self._on_state(state, reason)
            except Exception:
                log.exception("%s: state callback failed", self.url)


def _raise_on_nack(msg_type: int, msg: Message) -> None:
    if msg.type != MsgType.ACK:
        return
    ack = Ack.from_message(msg)
    if ack.status != Status.OK:
        raise DeviceError(f"device refused command 0x{msg_type:02x}: {ack.status.name}")
