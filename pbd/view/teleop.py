"""The virtual handheld controller: a 6D gizmo in the browser as a teleop input source.

Without the paper's headset and haptic controller, a person drags a
transform gizmo (``/controller``) in the viewer. The clutch decides whether
the robot should follow: *engaged*, the consumer (``pbd.teach``) maps the
controller's motion onto the TCP; *paused*, the person can re-grip the gizmo
elsewhere without moving the robot, exactly like the clutch button of a
physical controller. Buttons (grasp, release, waypoint by default) are
momentary: a press is reported in the next sample published and in the next
``read()``, then cleared, so a poll at any rate sees every press once.

With a :class:`pbd.view.access.ViewerAccess` that requires pairing, a gizmo
drag, clutch change or button press from an unpaired browser publishes
nothing: the gizmo and the clutch snap back to the last accepted state.

Every change (gizmo move, clutch, button) publishes a :class:`TeleopSample`
to the ``on_sample`` callbacks. Those run on viser's event loop, in order:
keep them short (hand the sample to a queue if the work is long).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import viser

from pbd.geometry import Matrix
from pbd.view.access import ViewerAccess
from pbd.view.poses import from_viser, to_viser

DEFAULT_BUTTONS = ("grasp", "release", "waypoint")
GIZMO_NAME = "/controller"


@dataclass(frozen=True)
class TeleopSample:
    """One reading of a teleoperation input device.

    ``pose`` is world_T_controller (4x4), ``buttons`` the buttons pressed since
    the previous reading, ``engaged`` the clutch state, ``stamp`` the source's
    clock (s).
    """

    pose: Matrix
    buttons: frozenset[str]
    engaged: bool
    stamp: float


class GizmoTeleopSource:
    """Teleoperation input from a transform gizmo plus clutch and buttons in the GUI."""

    def __init__(
        self,
        server: viser.ViserServer,
        *,
        initial_pose: Matrix | None = None,
        buttons: Sequence[str] = DEFAULT_BUTTONS,
        clock: Callable[[], float] = time.monotonic,
        scale: float = 0.15,
        access: ViewerAccess | None = None,
    ) -> None:
        self._clock = clock
        self.access = access or ViewerAccess(None)
        self._lock = threading.Lock()
        self._callbacks: list[Callable[[TeleopSample], None]] = []
        self._pose = np.eye(4) if initial_pose is None else np.array(initial_pose, dtype=float)
        self._engaged = False
        self._pending: set[str] = set()
        self._latest: TeleopSample | None = None
        wxyz, position = to_viser(self._pose)
        self.gizmo = server.scene.add_transform_controls(
            GIZMO_NAME, scale=scale, wxyz=wxyz, position=position
        )
        self.gizmo.on_update(self._on_gizmo)
        with server.gui.add_folder("Handheld controller"):
            self.clutch = server.gui.add_checkbox("Engaged (clutch)", initial_value=False)
            self.clutch.on_update(self._on_clutch)
            self.button_handles = {}
            for name in buttons:
                handle = server.gui.add_button(name.capitalize())
                handle.on_click(self._button_callback(name))
                self.button_handles[name] = handle

    # -- the source API -----------------------------------------------------------
    def read(self) -> TeleopSample | None:
        """The latest sample (None before any input) with every press since the last read."""
        with self._lock:
            if self._latest is None:
                return None
            sample = TeleopSample(
                self._latest.pose.copy(),
                frozenset(self._pending),
                self._latest.engaged,
                self._latest.stamp,
            )
            self._pending.clear()
            return sample

    def on_sample(self, callback: Callable[[TeleopSample], None]) -> None:
        """Call ``callback(sample)`` on every gizmo move, clutch change and button press."""
        self._callbacks.append(callback)

    @property
    def engaged(self) -> bool:
        return self._engaged

    # -- programmatic input (the GUI calls the same paths) --------------------------
    def set_engaged(self, engaged: bool) -> None:
        """Engage or pause the clutch."""
        self._publish(engaged=engaged)
        self.clutch.value = engaged

    def press(self, button: str) -> None:
        """Press a button once."""
        if button not in self.button_handles:
            raise ValueError(f"unknown button {button!r}; known: {sorted(self.button_handles)}")
        self._publish(button=button)

    def move_to(self, pose: Matrix) -> None:
        """Place the gizmo (e.g. on the TCP when teaching starts) and publish the pose."""
        self.gizmo.wxyz, self.gizmo.position = to_viser(pose)
        self._publish(pose=pose)

    # -- internals ------------------------------------------------------------------
    async def _on_gizmo(self, event: viser.TransformControlsEvent) -> None:
        # async with no await: runs atomically on viser's loop, in message order
        target = event.target
        if not self.access.allows(event.client_id):
            with self._lock:
                target.wxyz, target.position = to_viser(self._pose)  # snap back, for every client
            self.access.refuse(event.client_id, "moving the controller")
            return
        self._publish(pose=from_viser(target.wxyz, target.position))

    async def _on_clutch(self, event: viser.GuiEvent) -> None:
        if event.client_id is None:  # the echo of set_engaged, already published
            return
        if not self.access.allows(event.client_id):
            self.clutch.value = self._engaged
            self.access.refuse(event.client_id, "the clutch")
            return
        self._publish(engaged=bool(event.target.value))

    def _button_callback(self, name: str):
        async def clicked(event: viser.GuiEvent) -> None:
            if not self.access.allows(event.client_id):
                self.access.refuse(event.client_id, f"the {name} button")
                return
            self._publish(button=name)

        return clicked

    def _publish(
        self, *, pose: Matrix | None = None, engaged: bool | None = None, button: str | None = None
    ) -> None:
        with self._lock:
            if pose is not None:
                self._pose = np.array(pose, dtype=float)
            if engaged is not None:
                self._engaged = engaged
            if button is not None:
                self._pending.add(button)
            pressed = frozenset() if button is None else frozenset({button})
            sample = TeleopSample(self._pose.copy(), pressed, self._engaged, self._clock())
            self._latest = sample
            callbacks = list(self._callbacks)
        for callback in callbacks:
            callback(sample)
