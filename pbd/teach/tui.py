"""The terminal interface of ``pbd teach``: what the operator needs to see, one screen.

:func:`render` is pure (session -> lines) so it is tested without a
terminal; :class:`TerminalLoop` runs the session paced to the wall clock,
reads keys without blocking (raw mode, restored on exit) and redraws at
``redraw_hz``. Keys go to the keyboard source when it is the input; with
any other input the button keys still work (keyframes, gripper, save).
"""

from __future__ import annotations

import os
import select
import sys
import termios
import time
import tty
from collections.abc import Callable
from typing import TextIO

import numpy as np

from pbd.teach import buttons as B
from pbd.teach.guidance import ObstacleClearance, guidance
from pbd.teach.keyboard import BUTTON_KEYS, HELP, KeyboardSource
from pbd.teach.pacing import WallClockPace
from pbd.teach.session import TeachSession

QUIT_KEYS = ("q", "\x03")


def _rpy(r: np.ndarray) -> tuple[float, float, float]:
    """Roll, pitch, yaw (deg) of a rotation matrix (ZYX)."""
    pitch = float(np.arcsin(np.clip(-r[2, 0], -1.0, 1.0)))
    roll = float(np.arctan2(r[2, 1], r[2, 2]))
    yaw = float(np.arctan2(r[1, 0], r[0, 0]))
    return tuple(float(np.degrees(a)) for a in (roll, pitch, yaw))  # type: ignore[return-value]


def render(
    session: TeachSession,
    input_name: str,
    width: int = 100,
    clearance: ObstacleClearance | None = None,
) -> list[str]:
    """The screen as lines of text (``clearance``: the nearest obstacle's line too)."""
    tel = session.teleop
    tcp = session.cell.arm.tcp_pose()
    p = tcp[:3, 3] * 1000
    roll, pitch, yaw = _rpy(tcp[:3, :3])
    sample = session.last_sample
    clutch = "ENGAGED" if sample is not None and sample.engaged else "paused"
    speed = ""
    if isinstance(session.source, KeyboardSource):
        lin, ang = session.source.step
        speed = f"  step {lin * 1000:.0f} mm / {np.degrees(ang):.1f} deg"
    lines = [
        f"pbd teach  input {input_name}  t={session.cell.clock.now():7.2f} s",
        f"mode {tel.mode.upper():7s} clutch {clutch:8s} gains {tel.gain_set}{speed}",
        f"TCP  x {p[0]:7.1f}  y {p[1]:7.1f}  z {p[2]:7.1f} mm   "
        f"r {roll:6.1f}  p {pitch:6.1f}  y {yaw:6.1f} deg",
    ]
    est = session.object_in_view()
    if est is None:
        lines.append("object in view: none (press p to perceive)")
    else:
        d = np.linalg.norm(est.pose[:3, 3] - tcp[:3, 3]) * 1000
        lines.append(f"object in view: {est.instance_id}  {d:.0f} mm from the TCP")
    lines += [line[:width] for line in guidance(session, clearance)]
    status = session.cell.gripper.status()
    held = session.grip.instance_id if session.grip else "nothing"
    pressure = ""
    if session.pressure is not None:
        pr = session.pressure
        pressure = f"  pressure {pr.min / 1000:.1f}-{pr.max / 1000:.1f} kPa"
    lines.append(
        f"gripper {status.width_m * 1000:5.1f} mm  {status.force_n:4.1f} N  holding {held}"
        f"{pressure}"
    )
    stats = session.input_stats()
    if stats is not None:
        lines.append(f"input: {stats.summary()}"[:width])
    marks = [f"[x] {k}" if k in session.keyframes else f"[ ] {k}" for k in B.KEYFRAMES]
    lines.append("keyframes " + "  ".join(marks))
    missing = session.missing()
    lines.append("missing: " + (", ".join(missing) if missing else "none - press S to save"))
    lines.append("-" * min(width, 100))
    for ev in list(session.events)[-6:]:
        lines.append(f"{ev.time:7.2f} {ev.kind:13s} {ev.message}"[:width])
    lines.append("-" * min(width, 100))
    lines += [line[:width] for line in HELP]
    return lines


class TerminalLoop:
    """Run a session in the terminal until quit (or the scripted input ends)."""

    def __init__(
        self,
        session: TeachSession,
        input_name: str,
        *,
        stdin: TextIO = sys.stdin,
        stdout: TextIO = sys.stdout,
        redraw_hz: float = 10.0,
        finished: Callable[[], bool] = lambda: False,
        wall: Callable[[], float] = time.monotonic,
        clearance: ObstacleClearance | None = None,
    ) -> None:
        self.session = session
        self.clearance = clearance
        self.input_name = input_name
        self.stdin = stdin
        self.stdout = stdout
        self.redraw_period = 1.0 / redraw_hz
        self.finished = finished
        self.wall = wall
        self.quit = False

    def handle_key(self, key: str) -> None:
        if key in QUIT_KEYS:
            self.quit = True
            return
        source = self.session.source
        if isinstance(source, KeyboardSource):
            source.handle_key(key)
        elif key in BUTTON_KEYS:
            self.session.press(BUTTON_KEYS[key])

    def _read_keys(self) -> None:
        fd = self.stdin.fileno()
        while select.select([fd], [], [], 0)[0]:
            data = os.read(fd, 64)
            if not data:
                self.quit = True
                return
            for key in data.decode("utf-8", errors="ignore"):
                self.handle_key(key)

    def draw(self) -> None:
        cols = os.get_terminal_size(self.stdout.fileno()).columns if self.stdout.isatty() else 100
        text = "\n".join(
            line.ljust(cols - 1)[: cols - 1]
            for line in render(self.session, self.input_name, cols, self.clearance)
        )
        self.stdout.write("\x1b[H\x1b[2J" + text + "\n")
        self.stdout.flush()

    def run(self) -> None:
        fd = self.stdin.fileno()
        saved = termios.tcgetattr(fd)
        tty.setcbreak(fd)
        try:
            pace = WallClockPace(self.session, wall=self.wall)
            next_draw = self.wall()
            while not self.quit and not self.finished():
                self._read_keys()
                self.session.tick()
                now = self.wall()
                if now >= next_draw:
                    self.draw()
                    next_draw = now + self.redraw_period
                pace.wait()
            self.draw()
        finally:
            termios.tcsetattr(fd, termios.TCSADRAIN, saved)
