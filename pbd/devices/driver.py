"""What every driver of a pbd-protocol device shares: a session, its lifecycle and state.

A driver owns one :class:`~pbd.devices.session.DeviceSession` (link, reader
thread, handshake, reconnection) and learns the device's identity in its
handshake. Opening, starting, the context manager and the state queries are
the same for the tactile sensor and the haptic controller; what each sends on
closing differs, so ``close`` stays theirs.
"""

from __future__ import annotations

from typing import TypeVar

from pbd.devices.errors import DeviceError
from pbd.devices.protocol import DeviceInfo
from pbd.devices.session import DeviceSession, DeviceState

D = TypeVar("D", bound="SessionDriver")


class SessionDriver:
    """Base of the drivers: ``open``/``start``/``with``, ``info`` and ``state``."""

    _session: DeviceSession
    _info: DeviceInfo | None = None

    @classmethod
    def open(cls: type[D], url: str, **kwargs) -> D:
        """A started driver for the device at ``url`` (see the constructor for options)."""
        driver = cls(url, **kwargs)
        driver.start()
        return driver

    def start(self: D) -> D:
        """Connect and run the handshake (identify the device, read what it reports)."""
        self._session.start()
        return self

    def close(self) -> None:
        """Release the link."""
        self._session.close()

    def __enter__(self: D) -> D:
        if self._info is None:
            self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def info(self) -> DeviceInfo:
        """Model, serial, firmware (and transducer serial) reported by the device."""
        if self._info is None:
            raise DeviceError(f"{type(self).__name__} not started")
        return self._info

    @property
    def state(self) -> DeviceState:
        """ok / stalled / fault / disconnected / connecting / closed."""
        return self._session.state

    @property
    def state_reason(self) -> str:
        """Why the device is in its state (empty when ok)."""
        return self._session.reason
