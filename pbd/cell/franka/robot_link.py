"""The engine process's side of the robot link: the child process, its state and its faults."""

from __future__ import annotations

import contextlib
import threading
import time
from typing import Any

import numpy as np

from pbd.cell.franka import child, layout, link
from pbd.cell.franka.errors import FrankaFault, FrankaUnavailable
from pbd.cell.franka.link_config import LinkConfig
from pbd.cell.franka.shared import SharedBlock

CONNECT_TIMEOUT_S = 60.0
"""Longest wait for the link process to import, start the control law, connect and report
(each child imports pbd)."""
REPLY_TIMEOUT_S = 30.0
CLOSE_TIMEOUT_S = 10.0
READER_JOIN_S = 5.0
"""Longest wait for the event reader to see the ended process's EOF before closing."""


class RobotLink:
    """Starts the link process and reads what it publishes."""

    def __init__(self, config: LinkConfig) -> None:
        self.config = config
        self.block = SharedBlock(layout.STATE_SIZE)
        self.process, self._conn = child.start("pbd.cell.franka.link:main", config, self.block.name)
        self.fault: str | None = None
        self._replies: dict[str, list[Any]] = {}
        self._cv = threading.Condition()
        self._closed = False
        self._reader: threading.Thread | None = None
        kind, payload = self._first_message()
        if kind != "ready":
            self._reap()
            raise FrankaUnavailable(payload)
        self.info: dict[str, Any] = payload
        self._reader = threading.Thread(target=self._read, name="franka-link-events", daemon=True)
        self._reader.start()

    def _first_message(self) -> tuple[str, Any]:
        deadline = time.monotonic() + CONNECT_TIMEOUT_S
        while time.monotonic() < deadline:
            if self._conn.poll(0.1):
                try:
                    return self._conn.recv()
                except EOFError:
                    break
            if self.process.poll() is not None:
                break
        return "fault", (
            f"the Franka link process for {self.config.host} did not start "
            f"(exit code {self.process.returncode})"
        )

    def _read(self) -> None:
        while True:
            try:
                kind, *payload = self._conn.recv()
            except (EOFError, OSError):
                with self._cv:
                    if not self._closed and self.fault is None:
                        self.fault = f"the Franka link process for {self.config.host} ended"
                    self._cv.notify_all()
                return
            with self._cv:
                if kind == "fault":
                    self.fault = payload[0]
                else:
                    self._replies.setdefault(kind, []).append(payload)
                self._cv.notify_all()

    # -- state --------------------------------------------------------------------
    def snapshot(self) -> np.ndarray:
        return self.block.read()

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        s = self.block.read()
        return s[layout.Q], layout.joint_velocity(s)

    def time(self) -> float:
        return float(self.block.read()[layout.TIME])

    def check(self) -> None:
        """Raise the link's fault, if it has one."""
        if self.fault is not None:
            raise FrankaFault(self.fault)

    def sleep(self, seconds: float) -> None:
        """Sleep up to ``seconds``; a fault reported meanwhile ends it at once."""
        with self._cv:
            if self.fault is None:
                self._cv.wait(seconds)

    # -- commands -----------------------------------------------------------------
    def send(self, *message: Any) -> None:
        if self._closed:
            raise FrankaFault(f"the Franka link for {self.config.host} is closed")
        try:
            self._conn.send_bytes(link.encode(message))
        except (OSError, ValueError) as exc:
            raise FrankaFault(f"the Franka link process for {self.config.host} is gone") from exc

    def request(self, message: tuple[Any, ...], reply: str, *, in_fault: bool = False) -> list[Any]:
        """Send a command and wait for its reply (``in_fault``: also while faulted)."""
        self.send(*message)
        kind = reply
        deadline = time.monotonic() + REPLY_TIMEOUT_S
        with self._cv:
            while not self._replies.get(kind):
                if not in_fault and self.fault is not None:
                    raise FrankaFault(self.fault)
                left = deadline - time.monotonic()
                if left <= 0 or self.process.poll() is not None:
                    raise FrankaFault(f"the Franka link for {self.config.host} did not answer")
                self._cv.wait(min(left, 0.1))
            return self._replies[kind].pop(0)

    def recover(self) -> None:
        """libfranka's automatic error recovery; the motion restarts from rest."""
        if self.fault is None:
            return
        (error,) = self.request(("recover",), "recovered", in_fault=True)
        if error is not None:
            raise FrankaFault(f"automatic error recovery failed: {error}")
        with self._cv:
            self.fault = None

    def close(self) -> None:
        """End the motion at rest and stop the process (idempotent)."""
        if self._closed:
            return
        with contextlib.suppress(OSError, ValueError):
            self._conn.send_bytes(link.encode(("close",)))
        self._closed = True
        self._reap(CLOSE_TIMEOUT_S)

    def _reap(self, timeout_s: float = 0.0) -> None:
        child.stop(self.process, timeout_s)
        if self._reader is not None:
            # the process has ended, so its end of the connection is closed: the reader
            # sees EOF and returns. Closed under a reader still in recv(), the connection
            # failed there with a TypeError (seen once in a loaded suite run)
            self._reader.join(READER_JOIN_S)
        self._conn.close()
        self.block.close()
