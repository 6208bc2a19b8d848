"""Relative teleoperation with a clutch, through the control multiplexer.

The paper: "the robot replicates the relative movements of the handheld
controller ... calculating an offset transformation for the handheld
controller each time teleoperation is activated". Here:

- :class:`Clutch` latches (controller pose, TCP reference) when the clutch
  engages; the target is the latched TCP pose moved by the controller's
  motion since then. Translation is applied in the world (table) frame and
  rotation about the TCP's own origin, so "hand to the right" is "robot to
  the right" whatever the hand's attitude (the multiplexer's own relative
  mode composes motion in the device's frame instead, which rotates the
  mapping with the controller's grip; that is why this module latches
  itself and submits absolute targets). Pause and resume re-latch: the
  target at engagement *is* the reference, so there is no jump.
- per-sample jumps of the controller above ``max_step_m`` / ``max_step_rad``
  are rejected (a tracking glitch); a device that really teleported is then
  silent to the multiplexer, which times out to hold; the next good sample
  re-latches.
- a stream that stalls with the clutch held (the deadman holds the robot) and
  resumes keeps its latch when the latched mapping's target is within one
  accepted step (``max_step_m`` / ``max_step_rad``) of where the robot held: the
  robot then finishes the move it was making and the hand-to-TCP offset is the
  one the operator set, instead of a re-latch at the held pose that would shift
  every later target by the lag at the stall and by the hand's motion during
  it. Farther than a step, it re-latches at the held pose (no jump), and says
  how far the hand went.
- targets are clamped into the workspace box; the multiplexer then applies
  its speed, acceleration and box limits and the dual-gain task-space PID
  (slow far, fast near, with hysteresis) on the error between target and
  reference, e(t) = x_c(t) - x(t).
- the multiplexer's twist is integrated into a TCP *reference* that the arm
  tracks (``Arm.track`` of the cell interface): the reference is the rate- and box-limited
  setpoint a Cartesian robot interface would receive.

Poses are world-frame 4x4 at the interface; the multiplexer works in the
robot's base frame.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pbd import geometry
from pbd.control.multiplexer import HOLD, ControlMultiplexer, MuxEvent, SourceKind
from pbd.control.safety import SafetyLimits
from pbd.geometry import Matrix
from pbd.teach.sources import TeleopSample

log = logging.getLogger(__name__)

SOURCE = "teleop"

TEACH_LIMITS = SafetyLimits(max_linear_speed=0.15, max_angular_speed=0.8)
"""Slower than the multiplexer's defaults: a person steers, close to the parts."""


@dataclass(frozen=True)
class TeleopConfig:
    """Bounds of teleoperation (SI units; the workspace box is in the base frame)."""

    limits: SafetyLimits = TEACH_LIMITS
    timeout: float = 0.2
    """Seconds without a fresh sample before the robot holds (deadman)."""
    max_step_m: float = 0.05
    """Largest controller motion accepted between two samples, m."""
    max_step_rad: float = 0.5
    """Largest controller rotation accepted between two samples, rad."""
    motion_scale: float = 1.0
    """TCP translation per metre of controller translation."""


@dataclass(frozen=True)
class TeleopEvent:
    """Something the operator should know about (shown in the terminal, recorded)."""

    time: float
    kind: str
    """engaged, paused, relatched, resumed, jump_rejected, hold, teleop."""
    message: str


class Clutch:
    """Latch controller and TCP poses on engagement; map controller motion onto the TCP."""

    def __init__(self, motion_scale: float = 1.0) -> None:
        self.motion_scale = float(motion_scale)
        self._device0: Matrix | None = None
        self._tcp0: Matrix | None = None

    @property
    def latched(self) -> bool:
        return self._device0 is not None

    def engage(self, device: Matrix, tcp: Matrix) -> None:
        """Latch: from now on the TCP follows the device's motion from here."""
        self._device0 = np.array(device, dtype=float)
        self._tcp0 = np.array(tcp, dtype=float)

    def release(self) -> None:
        self._device0 = self._tcp0 = None

    def target(self, device: Matrix) -> Matrix:
        """TCP target for the device's current pose (equals the latched TCP at engagement)."""
        if self._device0 is None or self._tcp0 is None:
            raise RuntimeError("clutch is not engaged")
        d0, t0 = self._device0, self._tcp0
        out = np.eye(4)
        out[:3, 3] = t0[:3, 3] + self.motion_scale * (device[:3, 3] - d0[:3, 3])
        out[:3, :3] = device[:3, :3] @ d0[:3, :3].T @ t0[:3, :3]
        return out

    def device_for(self, tcp: Matrix) -> Matrix:
        """The device pose whose :meth:`target` is ``tcp`` (the mapping inverted)."""
        if self._device0 is None or self._tcp0 is None:
            raise RuntimeError("clutch is not engaged")
        d0, t0 = self._device0, self._tcp0
        out = np.eye(4)
        out[:3, 3] = d0[:3, 3] + (tcp[:3, 3] - t0[:3, 3]) / self.motion_scale
        out[:3, :3] = tcp[:3, :3] @ t0[:3, :3].T @ d0[:3, :3]
        return out


def integrate(pose: Matrix, twist: np.ndarray, dt: float) -> Matrix:
    """Pose moved by a base-frame twist for ``dt`` (rotation about the pose's origin)."""
    out = np.array(pose, dtype=float)
    out[:3, 3] += twist[:3] * dt
    w = twist[3:] * dt
    angle = float(np.linalg.norm(w))
    if angle > 0.0:
        out[:3, :3] = geometry.axis_angle(w / angle, angle) @ out[:3, :3]
    return out


class Teleoperator:
    """Input samples in, a safe streamed TCP target for the arm out.

    ``arm`` needs ``tcp_pose()``, ``world_T_base`` and ``track(world_T_tcp)``.
    ``world_T_input`` maps the device's frame to the world (a registration;
    identity for sources already in the world frame).
    """

    def __init__(
        self,
        arm,
        config: TeleopConfig | None = None,
        *,
        world_T_input: Matrix | None = None,
        on_event: Callable[[TeleopEvent], None] | None = None,
    ) -> None:
        self.arm = arm
        self.config = config or TeleopConfig()
        self.world_T_input = np.eye(4) if world_T_input is None else np.array(world_T_input)
        self.on_event = on_event
        self.base_T_world = geometry.invert(arm.world_T_base)
        self.mux = ControlMultiplexer(
            self.config.limits, self.config.timeout, on_event=self._mux_event
        )
        self.mux.add_source(SOURCE, SourceKind.TELEOPERATION, priority=10)
        self.clutch = Clutch(self.config.motion_scale)
        self.reference = self.base_T_world @ arm.tcp_pose()
        """base_T_tcp setpoint the arm tracks."""
        self.target: Matrix | None = None
        """Last accepted base_T_tcp target (None when paused)."""
        self.engaged = False
        self.rejected = 0
        self._rejecting = False
        self._last_device: Matrix | None = None
        self._stalled = False
        """The deadman held the robot with the clutch still latched (the stream went silent)."""
        self._now = 0.0

    # ------------------------------------------------------------------ state
    @property
    def mode(self) -> str:
        """``teleop`` while the controller drives the robot, else ``hold``."""
        return "teleop" if self.mux.active == SOURCE else "hold"

    @property
    def gain_set(self) -> str:
        """The PID's active gain set (``slow`` far from the target, ``fast`` near)."""
        return self.mux.pid.mode

    def reference_world(self) -> Matrix:
        return self.arm.world_T_base @ self.reference

    def input_for(self, world_T_tcp: Matrix) -> Matrix:
        """The controller pose (its own frame) that drives the TCP to ``world_T_tcp``
        while the clutch holds (raises RuntimeError when it is released)."""
        return geometry.invert(self.world_T_input) @ self.clutch.device_for(world_T_tcp)

    # ------------------------------------------------------------------ input
    def feed(self, sample: TeleopSample, now: float) -> bool:
        """Take one sample (at the consumer's time ``now``); True if it was submitted."""
        self._now = now
        device = self.world_T_input @ sample.pose
        if not sample.engaged:
            self._stalled = False
            if self.engaged:
                self.engaged = False
                self.clutch.release()
                self.mux.release(SOURCE)
                self.target = None
                self._emit("paused", "clutch released: the robot holds")
            self._last_device = device
            return False
        if self._stalled:
            self._resume(device)
        elif not self.engaged or not self.clutch.latched:
            self.engaged = True
            self.clutch.engage(device, self.reference_world())
            self._last_device = device
            self._emit("engaged", "clutch latched at the current TCP pose")
        elif self._jumped(device):
            self.rejected += 1
            if not self._rejecting:  # one event per glitch, not one per sample
                self._rejecting = True
                self._emit("jump_rejected", self._jump_message(device))
            return False
        self._rejecting = False
        self._last_device = device
        target = self.base_T_world @ self.clutch.target(device)
        lim = self.config.limits
        target[:3, 3] = np.clip(target[:3, 3], lim.workspace_min, lim.workspace_max)
        self.target = target
        self.mux.submit_pose(SOURCE, target, now)
        return True

    def _resume(self, device: Matrix) -> None:
        """The first sample after a stall: keep the latch if its target is a step away
        from where the robot held, else re-latch there (see the module's docstring)."""
        self._stalled = False
        self._last_device = device
        held = self.reference_world()
        target = self.clutch.target(device)
        dist = float(np.linalg.norm(target[:3, 3] - held[:3, 3]))
        angle = geometry.rotation_angle(held[:3, :3], target[:3, :3])
        if dist <= self.config.max_step_m and angle <= self.config.max_step_rad:
            self._emit("resumed", "input back: the clutch keeps its latch (no offset)")
            return
        self.clutch.engage(device, held)
        self._emit(
            "relatched",
            f"input back {dist * 1000:.0f} mm / {angle:.2f} rad from where the robot held: "
            "clutch latched at the current TCP pose",
        )

    def _jumped(self, device: Matrix) -> bool:
        last = self._last_device
        if last is None:
            return False
        dist = float(np.linalg.norm(device[:3, 3] - last[:3, 3]))
        angle = geometry.rotation_angle(last[:3, :3], device[:3, :3])
        return dist > self.config.max_step_m or angle > self.config.max_step_rad

    def _jump_message(self, device: Matrix) -> str:
        last = self._last_device
        assert last is not None
        dist = float(np.linalg.norm(device[:3, 3] - last[:3, 3]))
        angle = geometry.rotation_angle(last[:3, :3], device[:3, :3])
        return (
            f"controller jumped {dist * 1000:.0f} mm / {angle:.2f} rad in one sample "
            f"(limits {self.config.max_step_m * 1000:.0f} mm / {self.config.max_step_rad} rad): "
            "ignored"
        )

    # ------------------------------------------------------------------ control
    def step(self, now: float, dt: float) -> np.ndarray:
        """One control update: the multiplexer's safe twist moves the reference; returns it."""
        self._now = now
        twist = self.mux.update(now, self.reference, dt)
        self.reference = integrate(self.reference, twist, dt)
        self.arm.track(self.arm.world_T_base @ self.reference)
        return twist

    # ------------------------------------------------------------------ events
    def _mux_event(self, event: MuxEvent) -> None:
        if event.kind == "switch" and event.current == HOLD and event.reason == "timeout":
            # Deadman: the stream went silent. The latch is kept: the next good sample
            # resumes it, or re-latches when the hand went far (:meth:`_resume`).
            self._stalled = self.engaged and self.clutch.latched
            self.target = None
            self._emit("hold", f"no input for {self.config.timeout:g} s: the robot holds")
        elif event.kind == "switch" and event.current == SOURCE:
            self._emit("teleop", "teleoperation drives the robot")

    def _emit(self, kind: str, message: str) -> None:
        log.info("teleop %s: %s", kind, message)
        if self.on_event is not None:
            self.on_event(TeleopEvent(self._now, kind, message))
