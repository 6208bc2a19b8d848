"""A teaching session: teleoperate the cell, capture keyframes, demonstrate a task.

One :meth:`TeachSession.tick` = read the input source, run the buttons it
pressed, one teleoperation update (multiplexer -> reference -> arm), one
tick period of the cell, then perception (at ``perceive_hz``), the tactile
pressure while a grasp holds, haptic feedback and the recorder's streams.
Everything is on the cell's clock; the session never sleeps (the CLI paces
it to the wall clock).

What the operator does, in the paper's order: perceive the scene; drive to
pre-grasp, grasp (buttons capture each keyframe against the object in view);
close the gripper (the tactile sensor's readings while it holds give the
pressure range); lift to post-grasp; carry over the target; pre-place,
place, open, post-place; save. Each close on an object and each open over
a target is also a step of the demonstrated task.

The session only composes its parts, each with one job: input dispatch
(:mod:`~pbd.teach.dispatch`), what it sees (:mod:`~pbd.teach.scene_view`, the
engine's perception update), the grip state machine (:mod:`~pbd.teach.grip`),
keyframe capture (:mod:`~pbd.teach.capture`), registration
(:mod:`~pbd.teach.registration_flow`) and saving (:mod:`~pbd.teach.saving`).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from datetime import datetime, timezone
from functools import partial
from pathlib import Path

import numpy as np

from pbd.cell.interfaces import Cell
from pbd.dsl.objects import GraspParams, ObjectType, Provenance
from pbd.geometry import Matrix
from pbd.perception.scene_memory import ObjectEstimate
from pbd.teach import buttons as B
from pbd.teach.assist import Assist
from pbd.teach.capture import KeyframeCapture
from pbd.teach.demo import DemoAction, EventLog, OperatorEvent, TeachError, TeachOptions
from pbd.teach.dispatch import InputDispatch
from pbd.teach.grip import Grip, GripWatcher
from pbd.teach.keyframes import Keyframe, PressureStats
from pbd.teach.registration import Registration
from pbd.teach.registration_flow import RegistrationFlow
from pbd.teach.saving import Saver, SaveResult
from pbd.teach.scene_view import AVERAGE_OVER, TeachScene, mean_pose
from pbd.teach.sources import StreamStats, TeleopSample, TeleopSource
from pbd.teach.teleop import TeleopConfig, Teleoperator, TeleopEvent

__all__ = [
    "AVERAGE_OVER",
    "DemoAction",
    "OperatorEvent",
    "SaveResult",
    "TeachError",
    "TeachOptions",
    "TeachSession",
    "mean_pose",
]


class TeachSession:
    """Teleoperation, keyframes and the demonstrated task on one cell."""

    def __init__(
        self,
        cell: Cell,
        objects: dict[str, ObjectType],
        source: TeleopSource,
        *,
        library: Path | None = None,
        teleop: TeleopConfig | None = None,
        world_T_input: Matrix | None = None,
        options: TeachOptions | None = None,
        demonstration_id: str = "",
        wall_clock: Callable[[], datetime] = lambda: datetime.now(timezone.utc),
    ) -> None:
        self.cell = cell
        self.objects = objects
        self.options = options or TeachOptions()
        self.actions: list[DemoAction] = []
        self.log = EventLog(cell.clock.now)
        self.tick_listeners: list[Callable[[TeachSession], None]] = []
        """Called after every tick (recorder, haptics, the terminal view)."""
        self.on_registered: Callable[[Registration], None] | None = None
        """Called with each completed registration (the CLI saves it next to the cell)."""
        self.teleop = Teleoperator(
            cell.arm, teleop, world_T_input=world_T_input, on_event=self._teleop_event
        )
        self.scene = TeachScene(cell, objects)
        self.grip_watcher = GripWatcher(
            cell, self.scene, objects, self.options, self.log, self.actions
        )
        self.keyframe_capture = KeyframeCapture(cell, self.scene, self.grip_watcher, self.log)
        self.registration = RegistrationFlow(cell.table, self.teleop, self.log, self._registered)
        self.saver = Saver(
            objects,
            self.keyframe_capture,
            self.grip_watcher,
            self.options,
            self.log,
            library=library,
            demonstration_id=demonstration_id,
            wall_clock=wall_clock,
        )
        self.assist = Assist(self, self.log)
        self.input = InputDispatch(source, self.teleop, self._button_actions(), self.log)
        self._next_perceive = cell.clock.now()

    def _button_actions(self) -> dict[str, Callable[[], object]]:
        return {
            **{k: partial(self.capture, k) for k in B.KEYFRAMES},
            B.NEXT_KEYFRAME: self._capture_next,
            B.CLOSE: self.close_gripper,
            B.OPEN: self.open_gripper,
            B.PERCEIVE: self.perceive,
            B.SAVE: self.save,
            B.UNDO: self.keyframe_capture.undo,
            B.REGISTER_POINT: self.register_point,
            **{button: partial(self.assist.go, kind) for button, kind in B.ASSISTS.items()},
        }

    # ------------------------------------------------------------------ loop
    def tick(self) -> None:
        """One period: input, buttons, teleoperation, cell, perception, tactile, listeners."""
        cell, dt = self.cell, self.options.tick_s
        now = cell.clock.now()
        self.input.poll(now)
        self.teleop.step(now, dt)
        cell.clock.wait(dt)
        now = cell.clock.now()
        self.scene.after_tick(now)
        if now >= self._next_perceive:
            self._next_perceive = now + 1.0 / self.options.perceive_hz
            self.scene.look(now)
        self.grip_watcher.read_tactile(now)
        self.grip_watcher.watch(now)
        self.assist.watch()
        for listener in self.tick_listeners:
            listener(self)

    def input_stats(self) -> StreamStats | None:
        """What the input source dropped and why (networked sources and the viewer), else None."""
        stats = getattr(self.source, "stats", None)
        return stats if isinstance(stats, StreamStats) else None

    def run_until(self, done: Callable[[], bool], max_time: float) -> None:
        """Tick until ``done()`` or ``max_time`` seconds of cell time have passed."""
        end = self.cell.clock.now() + max_time
        while not done() and self.cell.clock.now() < end:
            self.tick()

    # ------------------------------------------------------------------ buttons
    def press(self, button: str) -> None:
        """Do what a button means; a refused action becomes an event, never an exception."""
        self.input.press(button)

    def _capture_next(self) -> Keyframe:
        nxt = self.next_keyframe()
        if nxt is None:
            raise TeachError("every keyframe is captured: save, or recapture one by name")
        return self.capture(nxt)

    # ------------------------------------------------------------------ registration
    def registration_marks(self) -> tuple[np.ndarray, ...]:
        """World positions of the marks to touch: the table's front-left, front-right, back-left."""
        return self.registration.marks()

    def register_point(self) -> Registration | None:
        """Take the controller's position (its own frame) as the next mark; register at three."""
        return self.registration.take(self.last_sample)

    def _registered(self, reg: Registration) -> None:
        if self.on_registered is not None:
            self.on_registered(reg)

    # ------------------------------------------------------------------ perception
    def perceive(self) -> list[str]:
        """Look now and record a look of the task at what is in view; returns the types
        known. With nothing but the held object in view (a look pressed while carrying,
        the part under the camera), no look is recorded: one there would find nothing
        when the task runs, and the task looks for its targets where the session saw
        them (:mod:`~pbd.teach.task_builder`)."""
        self.scene.look(self.cell.clock.now())
        types = self.scene.known_types()
        seen = self.scene.in_view()
        held = [e.instance_id for e in self.memory.instances() if e.held]
        if not seen and held:
            self.log.emit(
                "perceive",
                f"nothing in view but the held {held[0]}: no look recorded (the task looks "
                "for its targets where the session saw them)",
            )
            return list(types)
        if not seen:
            raise TeachError("no object in view: move the camera over the objects")
        self.actions.append(
            DemoAction("perceive", types=types, world_T_tcp=self.cell.arm.tcp_pose(), seen=seen)
        )
        self.log.emit("perceive", f"perceived {', '.join(seen)}")
        return list(types)

    @property
    def sightings(self) -> dict[str, Matrix]:
        """Where each instance was first seen from (see :class:`TeachScene`)."""
        return self.scene.sightings

    def latched_pose(self, est: ObjectEstimate) -> Matrix:
        """The object's pose to teach against: the mean of its recent observations."""
        return self.scene.latched_pose(est)

    def object_in_view(self, *, exclude: str | None = None) -> ObjectEstimate | None:
        """The known object nearest the TCP (not held, not ``exclude``)."""
        return self.scene.object_in_view(exclude=exclude)

    # ------------------------------------------------------------------ keyframes
    def missing(self) -> list[str]:
        """Keyframes still to capture (the grasp ones first), in order."""
        return self.keyframe_capture.missing()

    def next_keyframe(self) -> str | None:
        return self.keyframe_capture.next_keyframe()

    def capture(self, name: str) -> Keyframe:
        """Capture keyframe ``name`` at the measured TCP pose."""
        return self.keyframe_capture.capture(name)

    # ------------------------------------------------------------------ gripper
    def close_gripper(self) -> None:
        """Close on the object between the fingers: the demonstration grasp."""
        self.grip_watcher.close(self._pose_taught_against)

    def _pose_taught_against(self, est: ObjectEstimate) -> Matrix:
        """The grasp keyframes' object pose if ``est`` is the object taught, else its own."""
        pose = self.keyframe_capture.grasp_pose_of(est.instance_id)
        return self.scene.latched_pose(est) if pose is None else pose

    def open_gripper(self, width: float | None = None) -> None:
        """Open (to the grasp keyframe's opening by default): releases what is held."""
        grasp_kf = self.keyframes.get("grasp")
        grasp_width = grasp_kf.gripper_width if grasp_kf is not None else None
        if width is None:
            width = grasp_width if grasp_width is not None else self.cell.gripper.limits.max_width
        self.grip_watcher.open(width, grasp_width)

    # ------------------------------------------------------------------ results
    def taught(self, notes: list[str]) -> tuple[ObjectType, GraspParams | None, tuple | None]:
        """The object type taught and its grasp / placement blocks from the keyframes."""
        return self.saver.taught(notes)

    def provenance(self) -> Provenance:
        return self.saver.provenance()

    def save(self) -> SaveResult:
        """Check and write the taught blocks into the object library (atomic).

        Raises :class:`TeachError` (nothing to save), :class:`TeachRejected`
        (the frame rules refuse it; the file is untouched) or ValueError.
        """
        return self.saver.save()

    # ------------------------------------------------------------------ events
    def _teleop_event(self, event: TeleopEvent) -> None:
        self.log.emit(event.kind, event.message)

    # ------------------------------------------------------------------ the parts' state
    # Read by the recorder, the haptic feedback, the terminal view and the CLI.
    @property
    def source(self) -> TeleopSource:
        return self.input.source

    @property
    def last_sample(self) -> TeleopSample | None:
        return self.input.last_sample

    @property
    def events(self) -> deque[OperatorEvent]:
        return self.log.events

    @property
    def listeners(self) -> list[Callable[[OperatorEvent], None]]:
        return self.log.listeners

    @property
    def library(self) -> Path | None:
        return self.saver.library

    @property
    def demonstration_id(self) -> str:
        return self.saver.demonstration_id

    @property
    def memory(self):
        return self.scene.memory

    @property
    def eyes(self):
        return self.scene.eyes

    @property
    def last_perceived(self) -> list:
        return self.scene.last_perceived

    @property
    def grip(self) -> Grip | None:
        return self.grip_watcher.grip

    @property
    def pressure(self) -> PressureStats | None:
        return self.grip_watcher.pressure

    @property
    def last_pressure(self) -> tuple[float, float] | None:
        """(cell time, Pa) of the latest tactile reading taken."""
        return self.grip_watcher.last_pressure

    @property
    def release_width(self) -> float | None:
        return self.grip_watcher.release_width

    @property
    def keyframes(self) -> dict[str, Keyframe]:
        return self.keyframe_capture.keyframes

    @property
    def grasp_object(self) -> str | None:
        return self.keyframe_capture.grasp_object

    @property
    def grasp_object_pose(self) -> Matrix | None:
        return self.keyframe_capture.grasp_object_pose

    @property
    def place_target(self) -> str | None:
        return self.keyframe_capture.place_target

    @property
    def place_target_pose(self) -> Matrix | None:
        return self.keyframe_capture.place_target_pose

    @property
    def registration_points(self) -> list[np.ndarray]:
        return self.registration.points
