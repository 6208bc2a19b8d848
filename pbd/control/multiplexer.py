"""Control multiplexer: which source drives the TCP, and the safety filter after it.

Sources (teleoperation, autonomous, ...) register with a priority and submit
either pose targets or twists. Each :meth:`ControlMultiplexer.update` picks
the highest-priority source that has sent within ``timeout``; when none has,
the built-in ``hold`` source takes over (zero twist, reached by decelerating
within the TCP acceleration limit). Switches never jump:

- the PID is reset to the current pose (no integral or derivative carry-over);
- a *relative* source (the paper's teleoperation: the handheld controller's
  motion is applied to the TCP) is re-anchored: the offset
  ``current_pose @ inv(first_command)`` is taken at activation, so the robot
  starts exactly where it is;
- the output twist is rate-limited (max TCP acceleration), so even an
  absolute target or a stop changes velocity smoothly.

Safety limits apply to every source: TCP speed (one common scale factor, the
direction kept), a workspace box (the velocity towards a wall is limited so
the TCP brakes at the wall) and a latched stop with controlled deceleration.
Every switch, timeout and stop is reported through ``on_event``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pbd.control.pid import TaskSpacePID
from pbd.control.safety import SafetyFilter, SafetyLimits
from pbd.geometry import Matrix, invert

Vector = NDArray[np.float64]

HOLD = "hold"


class SourceKind(str, Enum):
    """What kind of input a source is (informational; priority decides)."""

    TELEOPERATION = "teleoperation"
    AUTONOMOUS = "autonomous"
    HOLD = "hold"


@dataclass(frozen=True)
class MuxEvent:
    """A switch of the active source, a timeout, or a stop."""

    time: float
    kind: str
    """``"switch"``, ``"stop"`` or ``"resume"``."""
    previous: str
    current: str
    reason: str


@dataclass
class _Source:
    name: str
    kind: SourceKind
    priority: int
    relative: bool
    last_time: float = -math.inf
    pose: Matrix | None = None
    twist: Vector | None = None
    released: bool = False
    offset: Matrix = field(default_factory=lambda: np.eye(4))


class ControlMultiplexer:
    """Arbitrates sources by priority and freshness; outputs a safe TCP twist.

    ``timeout`` (s): a source silent for longer is replaced (by a lower
    fresh source, or by hold). ``pid`` turns pose targets into twists
    (default: a :class:`TaskSpacePID` with the safety speed limits).
    """

    def __init__(
        self,
        limits: SafetyLimits | None = None,
        timeout: float = 0.1,
        pid: TaskSpacePID | None = None,
        on_event: Callable[[MuxEvent], None] | None = None,
    ) -> None:
        if timeout <= 0:
            raise ValueError("timeout must be positive")
        self.limits = limits or SafetyLimits()
        self.timeout = float(timeout)
        self.pid = pid or TaskSpacePID(
            max_linear_speed=self.limits.max_linear_speed,
            max_angular_speed=self.limits.max_angular_speed,
        )
        self.on_event = on_event
        self._sources: dict[str, _Source] = {}
        self.active = HOLD
        self.filter = SafetyFilter(self.limits)
        self._stopped = False

    # ---------------------------------------------------------------- sources
    def add_source(
        self,
        name: str,
        kind: SourceKind | str = SourceKind.AUTONOMOUS,
        priority: int = 0,
        *,
        relative: bool = False,
    ) -> None:
        """Register a source; higher ``priority`` wins. ``relative``: see module doc."""
        if name == HOLD or name in self._sources:
            raise ValueError(f"source name {name!r} is taken")
        self._sources[name] = _Source(name, SourceKind(kind), int(priority), bool(relative))

    def submit_pose(self, name: str, pose: Matrix, t: float) -> None:
        """A pose target (base frame; for relative sources, the device's pose)."""
        src = self._source(name)
        src.pose, src.twist = np.array(pose, dtype=float), None
        src.last_time, src.released = float(t), False

    def submit_twist(self, name: str, twist: ArrayLike, t: float) -> None:
        """A TCP twist ``[vx, vy, vz, wx, wy, wz]`` (base frame)."""
        src = self._source(name)
        tw = np.asarray(twist, dtype=float)
        if tw.shape != (6,) or not np.all(np.isfinite(tw)):
            raise ValueError("a twist is 6 finite numbers")
        src.twist, src.pose = tw.copy(), None
        src.last_time, src.released = float(t), False

    def release(self, name: str) -> None:
        """The source is done (hand back control at the next update)."""
        self._source(name).released = True

    def _source(self, name: str) -> _Source:
        try:
            return self._sources[name]
        except KeyError:
            raise ValueError(f"unknown source {name!r}") from None

    # ------------------------------------------------------------------- stop
    def stop(self, t: float, reason: str = "stop requested") -> None:
        """Latch a controlled stop: decelerate to zero and stay there until :meth:`resume`."""
        if not self._stopped:
            self._stopped = True
            self._emit(MuxEvent(t, "stop", self.active, HOLD, reason))

    def resume(self, t: float) -> None:
        """Clear a stop; sources compete again from the next update."""
        if self._stopped:
            self._stopped = False
            self._emit(MuxEvent(t, "resume", HOLD, self.active, "resumed"))

    @property
    def stopped(self) -> bool:
        """Whether a stop is latched."""
        return self._stopped

    # ----------------------------------------------------------------- update
    def _select(self, t: float) -> tuple[str, str]:
        """(source name, reason) of who should drive now."""
        best: _Source | None = None
        for src in self._sources.values():
            if src.released or t - src.last_time > self.timeout:
                continue
            if best is None or src.priority > best.priority:
                best = src
        prev = self._sources.get(self.active)
        if prev is not None and prev.released:
            why = "released"
        elif prev is not None and t - prev.last_time > self.timeout:
            why = "timeout"
        else:
            why = "priority" if best is not None else "no source"
        return (best.name if best is not None else HOLD), why

    def update(self, t: float, current_pose: Matrix, dt: float) -> Vector:
        """The safe twist to command now, given the measured TCP pose."""
        if dt <= 0:
            raise ValueError("dt must be positive")
        name, reason = (HOLD, "stopped") if self._stopped else self._select(t)
        if name != self.active:
            self._activate(name, reason, t, current_pose)
        src = self._sources.get(name)
        if src is None:
            desired = np.zeros(6)
        elif src.twist is not None:
            desired = src.twist.copy()
        else:
            target = src.offset @ src.pose if src.relative else src.pose
            desired = self.pid.update(current_pose, target, dt)
        return self.filter(desired, current_pose[:3, 3], dt)

    def _activate(self, name: str, reason: str, t: float, pose: Matrix) -> None:
        previous, self.active = self.active, name
        self.pid.reset(pose)
        src = self._sources.get(name)
        if src is not None and src.relative and src.pose is not None:
            src.offset = pose @ invert(src.pose)
        self._emit(MuxEvent(t, "switch", previous, name, reason))

    def _emit(self, event: MuxEvent) -> None:
        if self.on_event is not None:
            self.on_event(event)
