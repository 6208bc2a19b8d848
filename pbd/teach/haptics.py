"""Haptic feedback while teaching: contact and pressure rendered on the handheld controller.

While the fingers touch the object, the actuators on the side of the
controller that points along the fingers' closing axis vibrate (the
direction is taken into the controller's frame, so it follows the hand),
with an intensity that grows with the contact pressure *relative to the
object's fragility limit*: the operator feels how close the squeeze is to
what the part can take, not an absolute force. Contact ends -> the
actuators stop. Commands go through :class:`~pbd.devices.haptic.HapticController`
over the device's real protocol (the simulator on a pty in tests), on its
streaming path at ``rate_hz``.
"""

from __future__ import annotations

import logging

import numpy as np

from pbd.devices.errors import DeviceError
from pbd.devices.haptic import ContactRenderer, ContactRendering, HapticController

log = logging.getLogger(__name__)

DEFAULT_LIMIT_PA = 100_000.0
"""Pressure rendered at full intensity for an object without a fragility."""


class HapticFeedback:
    """Session tick listener that streams contact cues to a haptic controller."""

    def __init__(
        self,
        controller: HapticController,
        *,
        rate_hz: float = 50.0,
        full_scale_n: float = 20.0,
        renderer: ContactRenderer | None = None,
    ) -> None:
        self.controller = controller
        self.period = 1.0 / rate_hz
        self.full_scale_n = full_scale_n
        self.renderer = renderer or ContactRenderer(controller.layout, saturation_n=full_scale_n)
        self.last: ContactRendering | None = None
        self.sent = 0
        self.errors = 0
        self._next = 0.0
        self._touching = False

    def cue(self, session) -> tuple[np.ndarray, float] | None:
        """(direction in the controller frame, equivalent force N) of the contact, or None."""
        cell = session.cell
        status = cell.gripper.status()
        if not status.object_detected:
            return None
        world_dir = cell.arm.tcp_pose()[:3, 1]  # the fingers close along the TCP's y axis
        rot = np.eye(3)
        if session.last_sample is not None:
            rot = (session.teleop.world_T_input @ session.last_sample.pose)[:3, :3]
        direction = rot.T @ world_dir
        grip = session.grip
        limit = DEFAULT_LIMIT_PA
        if grip is not None:
            fragility = session.objects[grip.instance_id.split("#")[0]].fragility
            limit = fragility.max_contact_pressure if fragility else DEFAULT_LIMIT_PA
        if session.last_pressure is not None:
            force = self.full_scale_n * min(session.last_pressure[1] / limit, 1.0)
        else:
            force = status.force_n
        return direction, float(force)

    def on_tick(self, session) -> None:
        now = session.cell.clock.now()
        if now < self._next:
            return
        self._next = now + self.period
        cue = self.cue(session)
        try:
            if cue is None:
                if self._touching:
                    self._touching = False
                    self.controller.stop()
                    self.last = None
                return
            direction, force = cue
            self._touching = True
            self.last = self.controller.render_contact(direction * force, self.renderer)
            self.sent += 1
        except DeviceError as exc:
            # Feedback is a cue, not a safety function: log and keep teaching.
            self.errors += 1
            log.warning("haptic controller %s: %s", self.controller.url, exc)

    def attach(self, session) -> None:
        session.tick_listeners.append(self.on_tick)
