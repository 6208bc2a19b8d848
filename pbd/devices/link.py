"""Byte links opened by URL through pyserial's ``serial_for_url``.

Every driver talks to its device through a :class:`SerialLink`, so the same
driver runs on a USB CDC port (``/dev/ttyACM0``), a TCP bridge or simulator
(``socket://127.0.0.1:PORT``), a pty made by a simulator (``/dev/pts/N``) or
pyserial's in-memory ``loop://``. The link's one addition to pyserial is
:meth:`SerialLink.read_some`, which returns whatever has arrived as soon as
anything has (pyserial's ``read(n)`` waits for n bytes or the timeout on
sockets): it waits on the port's file descriptor and reads it directly.
"""

from __future__ import annotations

import contextlib
import os
import select

import serial

from pbd.devices.errors import DeviceDisconnected


class SerialLink:
    """An open pyserial port with prompt, chunked reads and uniform errors."""

    def __init__(self, port: serial.SerialBase, url: str) -> None:
        self.url = url
        self._port = port
        self._fd = _fileno(port)
        if self._fd is not None:
            port.timeout = 0

    def read_some(self, timeout: float) -> bytes:
        """Bytes that have arrived, waiting up to ``timeout`` s for the first one.

        Returns b"" on timeout; raises :class:`DeviceDisconnected` when the port
        is gone (USB unplugged, socket closed by the peer, pty hung up).
        """
        try:
            if self._fd is None:
                self._port.timeout = timeout
                first = self._port.read(1)
                if not first:
                    return b""
                waiting = self._port.in_waiting
                return first + self._port.read(waiting) if waiting else first
            ready, _, _ = select.select([self._fd], [], [], timeout)
            if not ready:
                return b""
            data = os.read(self._fd, 65536)  # serial ports and sockets alike, one syscall
            if not data:
                raise DeviceDisconnected(f"{self.url}: end of stream")
            return data
        except BlockingIOError:
            return b""
        except (serial.SerialException, OSError, ValueError) as exc:
            raise DeviceDisconnected(f"{self.url}: {exc}") from exc

    def write(self, data: bytes) -> None:
        """Write all of ``data``; raises :class:`DeviceDisconnected` on failure."""
        try:
            self._port.write(data)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise DeviceDisconnected(f"{self.url}: {exc}") from exc

    def reset_input(self) -> None:
        """Discard bytes received and not yet read."""
        try:
            self._port.reset_input_buffer()
        except (serial.SerialException, OSError) as exc:
            raise DeviceDisconnected(f"{self.url}: {exc}") from exc

    def close(self) -> None:
        """Close the port (idempotent, never raises)."""
        with contextlib.suppress(serial.SerialException, OSError):
            self._port.close()


def _fileno(port: serial.SerialBase) -> int | None:
    try:
        return port.fileno()
    except (AttributeError, NotImplementedError, serial.SerialException, OSError):
        return None


def open_device(url: str, baudrate: int = 115200, write_timeout: float = 1.0) -> SerialLink:
    """Open ``url`` (a device path, ``socket://host:port`` or ``loop://``) as a link.

    Raises :class:`DeviceDisconnected` with the reason when the port cannot be
    opened, so callers retry or report it in one place.
    """
    try:
        port = serial.serial_for_url(
            url, baudrate=baudrate, timeout=0.05, write_timeout=write_timeout
        )
    except (serial.SerialException, OSError, ValueError) as exc:
        raise DeviceDisconnected(f"cannot open {url}: {exc}") from exc
    return SerialLink(port, url)
