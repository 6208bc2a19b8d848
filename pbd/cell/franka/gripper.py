"""The Franka Hand as the cell's :class:`~pbd.cell.interfaces.Gripper`.

``pylibfranka.Gripper``'s commands block until the fingers settle, holding
the GIL, so they run in a process of their own; this side sends commands,
returns at once (the drivers' contract) and reads the Hand's state from a
shared block. A Franka grasp succeeds when the settled width lies within
``[width - epsilon_inner, width + epsilon_outer]``; commanding exactly the
object's width would report success without squeezing, so a grasp always
commands ``SQUEEZE_M`` below the width it expects. While idle the Hand's width
is read every ``IDLE_POLL_S``; fingers still creeping after a command has
returned (a simulated Hand's servo settles slowly) count as moving.
"""

from __future__ import annotations

import contextlib
import threading
import time
from dataclasses import replace
from multiprocessing.connection import Connection
from typing import Any

import numpy as np

from pbd.cell.franka import child
from pbd.cell.franka.errors import FrankaFault, FrankaUnavailable
from pbd.cell.franka.shared import SharedBlock
from pbd.cell.interfaces import GripperLimits, GripperStatus

WIDTH, MAX_WIDTH, BUSY, GRASPED, FORCE, DONE, ALIVE, CREEPING = range(8)
SIZE = 8
SQUEEZE_M = 0.005
"""How far below the expected width a grasp commands, so the fingers really press."""
WIDTH_TOLERANCE_M = 0.005
MIN_OBJECT_M = 0.002
"""A grasp that closed below this width held nothing."""
CONNECT_TIMEOUT_S = 60.0
IDLE_POLL_S = 0.005
"""How often the idle Hand's width is read (s): the suite waits 20 ms of steady status."""
CREEP_SPEED = 0.002
"""Finger speed (m/s) above which an idle Hand still counts as moving."""


def serve(conn: Connection, host: str, home: bool, shm_name: str) -> None:
    """The Hand's process: connect, (home), then run one command at a time."""
    import pylibfranka as pf

    block = SharedBlock(SIZE, shm_name)
    state = np.zeros(SIZE)
    try:
        hand = pf.Gripper(host)
        if home:
            hand.homing()
        s = hand.read_once()
    except Exception as exc:
        conn.send(("fault", f"cannot connect to the Franka Hand at {host}: {exc}"))
        block.close()
        return
    state[WIDTH], state[MAX_WIDTH], state[ALIVE] = s.width, s.max_width, 1.0
    block.write(state)
    version = int(hand.server_version())
    conn.send(("ready", {"server_version": version, "width": s.width, "max_width": s.max_width}))
    last = time.monotonic()
    try:
        while True:
            if not conn.poll(IDLE_POLL_S):
                s = hand.read_once()
                now = time.monotonic()
                speed = abs(s.width - state[WIDTH]) / max(now - last, 1e-6)
                last = now
                state[WIDTH], state[CREEPING] = s.width, float(speed > CREEP_SPEED)
                block.write(state)
                continue
            kind, *args = conn.recv()
            if kind == "close":
                return
            state[BUSY] = 1.0
            block.write(state)
            if kind == "move":
                hand.move(*args)
                state[GRASPED], state[FORCE] = 0.0, 0.0
            elif kind == "grasp":
                width, speed, force, eps_in, eps_out = args
                ok = hand.grasp(width, speed, force, eps_in, eps_out)
                s = hand.read_once()
                held = bool(ok) and s.width > MIN_OBJECT_M
                state[GRASPED], state[FORCE] = float(held), force if held else 0.0
            elif kind == "stop":
                hand.stop()
            s = hand.read_once()
            last = time.monotonic()
            state[WIDTH], state[BUSY], state[CREEPING] = s.width, 0.0, 1.0  # until a read says
            state[DONE] += 1
            block.write(state)
    except Exception as exc:
        conn.send(("fault", f"Franka Hand at {host}: {type(exc).__name__}: {exc}"))
    finally:
        state[ALIVE] = 0.0
        block.write(state)
        block.close()


class FrankaHand:
    """Non-blocking Hand commands; state from the Hand's process."""

    def __init__(self, host: str, limits: GripperLimits, *, home: bool = True) -> None:
        self.host = host
        self.limits = limits
        self.block = SharedBlock(SIZE)
        self.process, self._conn = child.start(
            "pbd.cell.franka.gripper:serve", host, home, self.block.name
        )
        self.fault: str | None = None
        self._sent = 0
        kind, payload = self._first_message()
        if kind != "ready":
            self.close()
            raise FrankaUnavailable(payload)
        self.info: dict[str, Any] = payload
        # the Hand measured its stroke when homing: a wider command is clamped to it
        stroke = float(payload["max_width"])
        if 0.0 < stroke < limits.max_width:
            self.limits = replace(limits, max_width=stroke)
        self._reader = threading.Thread(target=self._read, name="franka-hand-events", daemon=True)
        self._reader.start()

    def _first_message(self) -> tuple[str, Any]:
        deadline = time.monotonic() + CONNECT_TIMEOUT_S
        while time.monotonic() < deadline and self.process.poll() is None:
            if self._conn.poll(0.1):
                try:
                    return self._conn.recv()
                except EOFError:
                    break
        return "fault", f"the Franka Hand process for {self.host} did not start"

    def _read(self) -> None:
        try:
            while True:
                kind, payload = self._conn.recv()
                if kind == "fault":
                    self.fault = payload
        except (EOFError, OSError):
            return

    def _send(self, *message: Any) -> None:
        if self.fault is not None:
            raise FrankaFault(self.fault)
        try:
            self._conn.send(message)
        except (OSError, ValueError) as exc:
            raise FrankaFault(f"the Franka Hand process for {self.host} is gone") from exc
        self._sent += 1

    def move(self, width_m: float, speed_mps: float) -> None:
        lim = self.limits
        self._send("move", float(np.clip(width_m, 0.0, lim.max_width)),
                   float(np.clip(speed_mps, 1e-3, lim.max_speed)))  # fmt: skip

    def grasp(self, width_m: float, speed_mps: float, force_n: float) -> None:
        """Close toward ``width_m`` (0: until contact) and hold with ``force_n``."""
        lim = self.limits
        speed = float(np.clip(speed_mps, 1e-3, lim.max_speed))
        force = float(np.clip(force_n, 1.0, lim.max_force))
        if width_m <= 0.0:  # close until contact: any width it stops at counts
            self._send("grasp", 0.0, speed, force, 0.0, lim.max_width)
        else:
            target = max(0.0, width_m - SQUEEZE_M)
            self._send("grasp", target, speed, force,
                       SQUEEZE_M + WIDTH_TOLERANCE_M, WIDTH_TOLERANCE_M)  # fmt: skip

    def stop(self) -> None:
        """Stop after the running command (the Hand's process runs one call at a time)."""
        self._send("stop")

    def status(self) -> GripperStatus:
        s = self.block.read()
        return GripperStatus(
            width_m=float(s[WIDTH]),
            moving=bool(s[BUSY]) or bool(s[CREEPING]) or int(s[DONE]) < self._sent,
            object_detected=bool(s[GRASPED]),
            force_n=float(s[FORCE]),
            fault=self.fault,
        )

    def close(self) -> None:
        """Stop the Hand's process (idempotent)."""
        if self.process is None:
            return
        with contextlib.suppress(OSError, ValueError):
            self._conn.send(("close",))
        child.stop(self.process, 5.0)
        self._conn.close()
        self.block.close()
        self.process = None  # type: ignore[assignment]
