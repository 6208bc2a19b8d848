"""Serving a simulated device over a real pty or a TCP socket on loopback.

The :class:`DeviceServer` owns the I/O of one simulated device: a pty pair
made with ``os.openpty`` (the driver opens the slave path, e.g.
``/dev/pts/5``) or a TCP listener on 127.0.0.1 (the driver opens
``socket://127.0.0.1:PORT``). It runs one thread that feeds received bytes to
the device, lets it emit on its own clock, and writes without ever blocking
the device: like a device's transmit FIFO, droppable frames (stream
samples) that find the buffer full are dropped and counted, so the host sees
a sequence gap. It also injects transport faults: garbage bytes, a stall
and a disconnect.
"""

from __future__ import annotations

import contextlib
import errno
import logging
import os
import select
import socket
import threading
import time
import tty
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

log = logging.getLogger(__name__)


class Firmware(Protocol):
    """What a simulated device implements; the server calls it on its thread."""

    def attach(self, emit: Callable[[bytes, bool], bool]) -> None:
        """Receive the function that queues bytes for sending (returns False if dropped)."""

    def on_bytes(self, data: bytes, now: float) -> None:
        """Bytes from the host."""

    def on_tick(self, now: float) -> float | None:
        """Emit what is due at ``now``; return the next time to be called, or None."""

    def on_connect(self, now: float) -> None:
        """A host connected (TCP) or the server started (pty)."""

    def on_disconnect(self, now: float) -> None:
        """The host went away (TCP only)."""


@dataclass
class ServerStats:
    """What the transport did."""

    bytes_out: int = 0
    frames_queued: int = 0
    frames_dropped: int = 0
    connections: int = 0


class DeviceServer:
    """One simulated device served on ``pty`` or ``tcp://127.0.0.1:PORT`` (thread)."""

    def __init__(
        self,
        firmware: Firmware,
        *,
        tx_capacity: int = 16384,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.firmware = firmware
        self.stats = ServerStats()
        self.url: str | None = None
        self._clock = clock
        self._capacity = tx_capacity
        self._tx: deque[bytes] = deque()
        self._tx_bytes = 0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._master: int | None = None
        self._slave: int | None = None
        self._listener: socket.socket | None = None
        self._client: socket.socket | None = None
        self._stall_until = 0.0
        self._kick_r, self._kick_w = os.pipe()
        self._drop_client = False
        firmware.attach(self._emit)

    # --- lifecycle -------------------------------------------------------------------------

    def serve(self, where: str = "pty") -> str:
        """Start serving; returns the URL a driver opens (pty path or socket:// URL).

        ``where`` is ``pty`` or ``tcp://HOST:PORT`` / ``socket://HOST:PORT`` (port 0
        picks a free one). Only loopback hosts are accepted.
        """
        if where == "pty":
            self._master, self._slave = os.openpty()
            tty.setraw(self._slave)
            os.set_blocking(self._master, False)
            self.url = os.ttyname(self._slave)
        else:
            host, port = _parse_tcp(where)
            listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            listener.bind((host, port))
            listener.listen(1)
            listener.setblocking(False)
            self._listener = listener
            self.url = f"socket://{host}:{listener.getsockname()[1]}"
        self._thread = threading.Thread(target=self._run, name="device-sim", daemon=True)
        self._thread.start()
        return self.url

    def stop(self) -> None:
        """Stop the thread and release the pty or sockets (idempotent)."""
        self._stop.set()
        self._kick()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        for sock in (self._client, self._listener):
            if sock is not None:
                sock.close()
        for fd in (self._master, self._slave, self._kick_r, self._kick_w):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._master = self._slave = self._client = self._listener = None
        self._kick_r = self._kick_w = None

    # --- fault injection -------------------------------------------------------------------

    def inject_garbage(self, data: bytes) -> None:
        """Send raw bytes between frames (line noise)."""
        with self._lock:
            self._tx.append(bytes(data))
            self._tx_bytes += len(data)
        self._kick()

    def stall(self, seconds: float) -> None:
        """Send nothing for ``seconds``; stream frames due meanwhile are lost."""
        with self._lock:
            self._stall_until = self._clock() + seconds
        self._kick()

    def disconnect(self) -> None:
        """Close the host's TCP connection, as an unplugged cable would."""
        if self._listener is None:
            raise ValueError("disconnect needs a TCP server (a pty cannot be unplugged)")
        self._drop_client = True
        self._kick()

    @property
    def connected(self) -> bool:
        """Whether a host is attached (always True for a pty)."""
        return self._master is not None or self._client is not None

    def wake(self) -> None:
        """Re-read the clock now: a simulated clock moved (samples may be due)."""
        self._kick()

    # --- internals -------------------------------------------------------------------------

    def _emit(self, data: bytes, droppable: bool) -> bool:
        with self._lock:
            stalled = self._clock() < self._stall_until
            full = self._tx_bytes + len(data) > self._capacity
            if droppable and (stalled or full or not self.connected):
                self.stats.frames_dropped += 1
                return False
            self._tx.append(data)
            self._tx_bytes += len(data)
            self.stats.frames_queued += 1
        return True

    def _kick(self) -> None:
        if self._kick_w is not None:
            with contextlib.suppress(OSError):
                os.write(self._kick_w, b"k")

    def _fd(self) -> int | None:
        if self._master is not None:
            return self._master
        return self._client.fileno() if self._client is not None else None

    def _run(self) -> None:
        fw = self.firmware
        if self._master is not None:
            fw.on_connect(self._clock())
        deadline: float | None = None
        while not self._stop.is_set():
            now = self._clock()
            if self._drop_client:
                self._close_client(now)
            fd = self._fd()
            stalled = now < self._stall_until
            rlist = [self._kick_r]
            if fd is not None:
                rlist.append(fd)
            elif self._listener is not None:
                rlist.append(self._listener.fileno())
            wlist = [fd] if fd is not None and self._tx and not stalled else []
            wait = 0.05 if deadline is None else max(0.0, deadline - now)
            if stalled:
                wait = min(wait, self._stall_until - now)
            readable, _writable, _ = select.select(rlist, wlist, [], wait)
            now = self._clock()
            if self._kick_r in readable:
                os.read(self._kick_r, 4096)
            if self._listener is not None and fd is None and self._listener.fileno() in readable:
                self._accept(now)
                continue
            if fd is not None and fd in readable:
                data = self._read(fd)
                if data is None:
                    self._close_client(now)
                    continue
                fw.on_bytes(data, now)
            deadline = fw.on_tick(now)
            if fd is not None and self._tx and now >= self._stall_until:
                self._flush(fd)

    def _accept(self, now: float) -> None:
        try:
            client, _ = self._listener.accept()
        except BlockingIOError:
            return
        client.setblocking(False)
        client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._client = client
        self.stats.connections += 1
        self.firmware.on_connect(now)

    def _close_client(self, now: float) -> None:
        self._drop_client = False
        if self._client is not None:
            self._client.close()
            self._client = None
            with self._lock:
                self._tx.clear()
                self._tx_bytes = 0
            self.firmware.on_disconnect(now)

    def _read(self, fd: int) -> bytes | None:
        try:
            data = os.read(fd, 65536) if self._master is not None else self._client.recv(65536)
        except BlockingIOError:
            return b""
        except OSError as exc:
            if self._master is not None and exc.errno == errno.EIO:
                return b""
            return None
        if not data and self._client is not None:
            return None
        return data

    def _flush(self, fd: int) -> None:
        with self._lock:
            while self._tx:
                chunk = self._tx[0]
                try:
                    if self._master is not None:
                        n = os.write(fd, chunk)
                    else:
                        n = self._client.send(chunk)
                except OSError:  # full (BlockingIOError) or gone: retry on the next pass
                    return
                self.stats.bytes_out += n
                self._tx_bytes -= n
                if n < len(chunk):
                    self._tx[0] = chunk[n:]
                    return
                self._tx.popleft()


def _parse_tcp(where: str) -> tuple[str, int]:
    for prefix in ("tcp://", "socket://"):
        if where.startswith(prefix):
            rest = where[len(prefix) :]
            break
    else:
        raise ValueError(f"serve where? 'pty' or 'tcp://127.0.0.1:PORT', not {where!r}")
    host, _, port_text = rest.rpartition(":")
    if host != "localhost" and not host.startswith("127."):
        raise ValueError(f"simulators listen on loopback only, not {host!r}")
    try:
        port = int(port_text)
    except ValueError as exc:
        raise ValueError(f"bad port in {where!r}") from exc
    if not 0 <= port <= 65535:
        raise ValueError(f"bad port in {where!r}")
    return ("127.0.0.1" if host == "localhost" else host), port


class ServedFirmware:
    """Base of a simulated device: ``serve()`` it on a pty or TCP, ``stop()`` it."""

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self.clock = clock
        self._emit_fn: Callable[[bytes, bool], bool] | None = None
        self._server: DeviceServer | None = None

    def serve(self, where: str = "pty", tx_capacity: int = 16384) -> str:
        """Serve on a pty or loopback TCP in a thread; returns the URL to open."""
        self._server = DeviceServer(self, tx_capacity=tx_capacity, clock=self.clock)
        return self._server.serve(where)

    def stop(self) -> None:
        """Stop serving."""
        if self._server is not None:
            self._server.stop()

    @property
    def server(self) -> DeviceServer:
        """The transport (for transport-level fault injection)."""
        if self._server is None:
            raise RuntimeError("not serving")
        return self._server

    def __enter__(self):
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def attach(self, emit: Callable[[bytes, bool], bool]) -> None:
        """Called by the server with its send function."""
        self._emit_fn = emit

    def emit(self, data: bytes, droppable: bool = False) -> bool:
        """Queue bytes for the host; False if the transmit buffer dropped them."""
        return self._emit_fn(data, droppable) if self._emit_fn is not None else False

    def on_tick(self, now: float) -> float | None:
        """Nothing periodic by default."""
        return None

    def report(self) -> dict:
        """Counters of the emulated firmware (each simulator adds its own)."""
        return {}

    def on_connect(self, now: float) -> None:
        """Nothing to do by default."""

    def on_disconnect(self, now: float) -> None:
        """Nothing to do by default."""
