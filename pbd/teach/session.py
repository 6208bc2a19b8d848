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
"""

from __future__ import annotations

import logging
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from pbd import geometry
from pbd.cell.interfaces import Cell
from pbd.cell.perception import CellPerception
from pbd.cell.registry import tag_table
from pbd.dsl.objects import GraspParams, ObjectType, PlaceParams, Provenance
from pbd.geometry import Matrix
from pbd.perception.scene_memory import ObjectEstimate, SceneMemory, nearest
from pbd.teach import buttons as B
from pbd.teach.grasp_force import FALLBACK_FORCE, ForceSearch, force_search, pressure_problem
from pbd.teach.keyframes import Keyframe, PressureStats, grasp_params, place_params
from pbd.teach.library import Finding, TeachRejected, save_taught
from pbd.teach.registration import Registration, RegistrationError, register, table_marks
from pbd.teach.sources import StreamStats, TeleopSample, TeleopSource
from pbd.teach.teleop import TeleopConfig, Teleoperator, TeleopEvent

log = logging.getLogger(__name__)

AVERAGE_OVER = 10
"""Recent observations of a static object averaged into the pose taught against."""


def mean_pose(poses: list[Matrix]) -> Matrix:
    """Mean of nearby poses: mean position, rotation = the mean matrix projected on SO(3)."""
    out = np.eye(4)
    out[:3, 3] = np.mean([p[:3, 3] for p in poses], axis=0)
    u, _, vt = np.linalg.svd(np.mean([p[:3, :3] for p in poses], axis=0))
    r = u @ vt
    if np.linalg.det(r) < 0:
        u[:, -1] = -u[:, -1]
        r = u @ vt
    out[:3, :3] = r
    return out


@dataclass(frozen=True)
class TeachOptions:
    """How the demonstration grasp closes and how often the session looks."""

    force: float | None = None
    """Grasp force, N (default: the object's taught force, else derived from the part:
    :mod:`pbd.teach.grasp_force`)."""
    closing_speed: float = 0.02
    pressure_window: float = 0.3
    """Seconds of tactile readings, once the squeeze has settled, that give the range."""
    perceive_hz: float = 5.0
    tick_s: float = 0.01


@dataclass(frozen=True)
class OperatorEvent:
    """Something that happened in the session (shown, recorded, stamped on the cell clock)."""

    time: float
    kind: str
    message: str


@dataclass(frozen=True)
class DemoAction:
    """One step of the demonstrated task."""

    kind: str
    """perceive, grasp or place."""
    instance_id: str = ""
    target_id: str = ""
    types: tuple[str, ...] = ()
    world_T_tcp: Matrix | None = None


@dataclass(frozen=True)
class SaveResult:
    """What :meth:`TeachSession.save` wrote, corrected and warned about."""

    object_type: str
    grasp: GraspParams | None
    place: tuple[str, PlaceParams] | None
    notes: list[str]
    warnings: list[Finding]


class TeachError(Exception):
    """An operator action that cannot be done now (the message says why and what to do)."""


@dataclass
class _Grip:
    """The demonstration grasp in progress."""

    instance_id: str
    tcp_T_object: Matrix
    force: float
    settled_at: float | None = None
    last_force: float = -1.0
    pressures: list[float] = field(default_factory=list)
    search: ForceSearch | None = None
    """The closed loop choosing the force, when it is derived from the part."""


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
        self.source = source
        self.library = library
        self.options = options or TeachOptions()
        self.demonstration_id = demonstration_id
        self._wall_clock = wall_clock
        self.memory = SceneMemory()
        self.eyes = CellPerception(cell.camera, tag_table(objects))
        self.teleop = Teleoperator(
            cell.arm, teleop, world_T_input=world_T_input, on_event=self._teleop_event
        )
        self.keyframes: dict[str, Keyframe] = {}
        self.actions: list[DemoAction] = []
        self.events: deque[OperatorEvent] = deque(maxlen=200)
        self.listeners: list[Callable[[OperatorEvent], None]] = []
        self.tick_listeners: list[Callable[[TeachSession], None]] = []
        """Called after every tick (recorder, haptics, the terminal view)."""
        self.last_sample: TeleopSample | None = None
        self.grasp_object: str | None = None
        self.grasp_object_pose: Matrix | None = None
        self.place_target: str | None = None
        self.place_target_pose: Matrix | None = None
        self.grip: _Grip | None = None
        self._closing: tuple[str, Matrix, float] | None = None
        self._search: ForceSearch | None = None
        self._recent: dict[str, deque[Matrix]] = {}
        self.registration_points: list[np.ndarray] = []
        self.on_registered: Callable[[Registration], None] | None = None
        """Called with each completed registration (the CLI saves it next to the cell)."""
        self.last_pressure: tuple[float, float] | None = None
        """(cell time, Pa) of the latest tactile reading taken."""
        self._last_grip: tuple[str, Matrix] | None = None
        self.pressure: PressureStats | None = None
        self.release_width: float | None = None
        self.last_perceived: list = []
        self._next_perceive = cell.clock.now()

    # ------------------------------------------------------------------ loop
    def tick(self) -> None:
        """One period: input, buttons, teleoperation, cell, perception, tactile, listeners."""
        cell, dt = self.cell, self.options.tick_s
        now = cell.clock.now()
        sample = self.source.read()
        if sample is not None:
            self.last_sample = sample
            self.teleop.feed(sample, now)
            for button in sorted(sample.buttons):
                self.press(button)
        self.teleop.step(now, dt)
        cell.clock.wait(dt)
        now = cell.clock.now()
        self.memory.update_held(cell.arm.tcp_pose(), now)
        if now >= self._next_perceive:
            self._next_perceive = now + 1.0 / self.options.perceive_hz
            self._look(now)
        tactile = cell.tactile
        if (self._closing or self.grip) and tactile is not None and tactile.limit is not None:
            # the tactile sensor streams while the squeeze is watched
            self.last_pressure = (now, tactile.pressure())
        self._watch_grip(now)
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
        try:
            if button in B.KEYFRAMES:
                self.capture(button)
            elif button == B.NEXT_KEYFRAME:
                nxt = self.next_keyframe()
                if nxt is None:
                    raise TeachError("every keyframe is captured: save, or recapture one by name")
                self.capture(nxt)
            elif button == B.CLOSE:
                self.close_gripper()
            elif button == B.OPEN:
                self.open_gripper()
            elif button == B.PERCEIVE:
                self.perceive()
            elif button == B.SAVE:
                self.save()
            elif button == B.REGISTER_POINT:
                self.register_point()
            else:
                return
        except (TeachError, TeachRejected, ValueError) as exc:
            self._event("refused", f"{button}: {exc}")

    # ------------------------------------------------------------------ registration
    def registration_marks(self) -> tuple[np.ndarray, ...]:
        """World positions of the marks to touch: the table's front-left, front-right, back-left."""
        return table_marks(self.cell.table)

    def register_point(self) -> Registration | None:
        """Take the controller's position (its own frame) as the next mark; register at three."""
        if self.last_sample is None:
            raise TeachError("no controller pose yet")
        self.registration_points.append(self.last_sample.pose[:3, 3].copy())
        n = len(self.registration_points)
        names = ("origin (front-left corner)", "x axis (front-right)", "xy plane (back-left)")
        self._event("register", f"point {n}/3 taken: {names[n - 1]}")
        if n < 3:
            return None
        points, self.registration_points = self.registration_points, []
        try:
            reg = register(points, self.registration_marks())
        except RegistrationError as exc:
            raise TeachError(f"registration failed: {exc}; touch the three marks again") from None
        self.teleop.world_T_input = reg.world_T_input
        self.teleop.clutch.release()  # re-latch in the new frame: no jump
        self._event(
            "registered",
            f"controller registered to the table: residual {reg.residual_rms * 1000:.1f} mm RMS, "
            f"{reg.residual_max * 1000:.1f} mm max",
        )
        if self.on_registered is not None:
            self.on_registered(reg)
        return reg

    # ------------------------------------------------------------------ perception
    def _look(self, now: float) -> None:
        self.last_perceived = self.eyes.update(self.memory, now)
        for obs in self.last_perceived:
            recent = self._recent.setdefault(obs.instance_id, deque(maxlen=AVERAGE_OVER))
            if recent and np.linalg.norm(recent[-1][:3, 3] - obs.pose[:3, 3]) > 0.003:
                recent.clear()  # it moved: only the observations at the new place count
            recent.append(np.array(obs.pose, dtype=float))

    def latched_pose(self, est: ObjectEstimate) -> Matrix:
        """The object's pose to teach against: the mean of its recent observations.

        A static object seen a few times is located better by the average
        (perception noise averages out) than by the latest detection.
        """
        recent = self._recent.get(est.instance_id)
        if not recent or est.held:
            return est.pose.copy()
        return mean_pose(list(recent))

    def perceive(self) -> list[str]:
        """Look now and record a Perceive step of the task; returns the types known."""
        now = self.cell.clock.now()
        self._look(now)
        types = tuple(sorted({e.object_type for e in self.memory.instances() if not e.held}))
        if not types:
            raise TeachError("no object in view: move the camera over the objects")
        self.actions.append(
            DemoAction("perceive", types=types, world_T_tcp=self.cell.arm.tcp_pose())
        )
        self._event("perceive", f"perceived {', '.join(types)}")
        return list(types)

    def object_in_view(self, *, exclude: str | None = None) -> ObjectEstimate | None:
        """The known object nearest the TCP (not held, not ``exclude``)."""
        known = [
            e
            for e in self.memory.instances()
            if not e.held
            and not e.lost
            and e.instance_id != exclude
            and e.object_type in self.objects
        ]
        return nearest(known, self.cell.arm.tcp_pose()[:3, 3])

    def _target_under(self, held: str) -> ObjectEstimate | None:
        """The known object nearest below the held one, in the horizontal plane."""
        obj = self.memory.get(held)
        if obj is None:
            return None
        known = [
            e
            for e in self.memory.instances()
            if not e.held and e.instance_id != held and e.object_type in self.objects
        ]
        return nearest(known, obj.pose[:3, 3], planar=True)

    # ------------------------------------------------------------------ keyframes
    def missing(self) -> list[str]:
        """Keyframes still to capture (the grasp ones first), in order."""
        return [k for k in B.KEYFRAMES if k not in self.keyframes]

    def next_keyframe(self) -> str | None:
        missing = self.missing()
        return missing[0] if missing else None

    def capture(self, name: str) -> Keyframe:
        """Capture keyframe ``name`` at the measured TCP pose."""
        now, tcp = self.cell.clock.now(), self.cell.arm.tcp_pose()
        width = float(self.cell.gripper.status().width_m)
        if self.grip is not None and self.last_pressure is not None:
            held = self.objects[self.grip.instance_id.split("#")[0]]
            measured = max(self.last_pressure[1], self.pressure.max if self.pressure else 0.0)
            if problem := pressure_problem(held, measured, self.grip.force):
                raise TeachError(f"{name} not captured: {problem}")
        if name in B.GRASP_KEYFRAMES:
            if self.grasp_object is None or (self.grip is None and name == "pre_grasp"):
                est = self.object_in_view()
                if est is None:
                    raise TeachError("no object in view to teach: perceive first")
                self.grasp_object, self.grasp_object_pose = est.instance_id, self.latched_pose(est)
                self._event("object", f"teaching {est.instance_id}")
            assert self.grasp_object_pose is not None
            relative = geometry.invert(self.grasp_object_pose) @ tcp
            kf = Keyframe(name, relative, tcp, self.grasp_object, now, width)
        else:
            held = self._held_object_pose()
            if held is None:
                raise TeachError(f"{name} needs the taught object in the gripper (close first)")
            instance, world_T_obj = held
            if self.place_target is None or name == "pre_place":
                target = self._target_under(instance)
                if target is None:
                    raise TeachError("no target under the object: perceive the target first")
                self.place_target = target.instance_id
                self.place_target_pose = self.latched_pose(target)
            assert self.place_target_pose is not None
            relative = geometry.invert(self.place_target_pose) @ world_T_obj
            kf = Keyframe(name, relative, tcp, self.place_target, now, width)
        self.keyframes[name] = kf
        p = kf.relative[:3, 3]
        self._event(
            "keyframe",
            f"{name} captured against {kf.instance_id}: "
            f"({p[0] * 1000:.1f}, {p[1] * 1000:.1f}, {p[2] * 1000:.1f}) mm",
        )
        return kf

    def _held_object_pose(self) -> tuple[str, Matrix] | None:
        """The object in the gripper, as if still held after an open (post-place)."""
        if self.grip is not None:
            return self.grip.instance_id, self.cell.arm.tcp_pose() @ self.grip.tcp_T_object
        if self._last_grip is not None:
            instance, tcp_T_object = self._last_grip
            return instance, self.cell.arm.tcp_pose() @ tcp_T_object
        return None

    # ------------------------------------------------------------------ gripper
    def _force_for(self, type_name: str) -> float:
        if self.options.force is not None:
            return self.options.force
        grasp = self.objects[type_name].grasp
        return grasp.gripper.force if grasp is not None else FALLBACK_FORCE

    def close_gripper(self) -> None:
        """Close on the object between the fingers: the demonstration grasp."""
        if self.grip is not None:
            raise TeachError(f"already holding {self.grip.instance_id}")
        est = self.object_in_view()
        if est is None:
            raise TeachError("no object known near the gripper: perceive first")
        otype = self.objects[est.object_type]
        pose = self.grasp_object_pose if est.instance_id == self.grasp_object else None
        if otype.fragility is not None:
            self._watch_pressure(otype.fragility.max_contact_pressure)
        self._search, self.pressure = None, None
        if self.options.force is None and otype.grasp is None:
            object_T_tcp = (
                geometry.invert(est.pose if pose is None else pose) @ self.cell.arm.tcp_pose()
            )
            self._search = force_search(self.cell, otype, object_T_tcp, self.options.closing_speed)
        force = self._search.begin() if self._search else self._force_for(est.object_type)
        if self._search is None:
            self.cell.gripper.grasp(0.0, self.options.closing_speed, force)
        self._closing = (est.instance_id, self.latched_pose(est) if pose is None else pose, force)
        how = " first (the force is derived from the part)" if self._search else ""
        self._event("close", f"closing on {est.instance_id} with {force:g} N{how}")

    def open_gripper(self, width: float | None = None) -> None:
        """Open (to the grasp keyframe's opening by default): releases what is held."""
        grasp_kf = self.keyframes.get("grasp")
        if width is None:
            limits = self.cell.gripper.limits
            width = grasp_kf.gripper_width if grasp_kf is not None else limits.max_width
        self.cell.gripper.move(width, self.cell.gripper.limits.max_speed)
        self._closing = None
        if self.grip is not None:
            grip = self.grip
            world_T_obj = self.cell.arm.tcp_pose() @ grip.tcp_T_object
            self.memory.detach(grip.instance_id, world_T_obj, self.cell.clock.now())
            self._last_grip = (grip.instance_id, grip.tcp_T_object)
            target = self._target_under(grip.instance_id)
            on = target.instance_id if target is not None else ""
            self.actions.append(DemoAction("place", grip.instance_id, on))
            self.release_width = (
                None if grasp_kf is None or width == grasp_kf.gripper_width else width
            )
            self.grip = None
            self._watch_pressure(None)
            self._event("open", f"released {grip.instance_id}" + (f" on {on}" if on else ""))
        else:
            self._event("open", f"gripper opening to {width * 1000:.0f} mm")

    def _watch_grip(self, now: float) -> None:
        """Contact -> a grip; once the squeeze settles, read the pressure window."""
        gripper = self.cell.gripper
        if self._closing is not None and self.grip is None:
            status = gripper.status()
            instance, world_T_obj, force = self._closing
            if status.object_detected:
                tcp_T_object = geometry.invert(self.cell.arm.tcp_pose()) @ world_T_obj
                self.grip = _Grip(instance, tcp_T_object, force, search=self._search)
                self.memory.attach(instance, tcp_T_object)
                self._closing = None
                self.actions.append(DemoAction("grasp", instance))
                self._event("contact", f"fingers closed on {instance}")
            elif not status.moving:
                self._closing = None
                self._watch_pressure(None)
                self._event("refused", f"close: the fingers missed {instance}")
            return
        grip = self.grip
        if grip is None or (self.pressure is not None and grip.settled_at is not None):
            return
        if grip.settled_at is None:
            force = gripper.status().force_n
            if grip.search.settled() if grip.search else force == grip.last_force:
                grip.settled_at = now  # the squeeze stopped rising (at the derived force)
                if grip.search is not None:
                    grip.force = grip.search.force
                    self._event("force", f"squeezing {grip.instance_id} with {grip.force:g} N")
            grip.last_force = force
            return
        if self.last_pressure is None or self.last_pressure[0] != now:
            return
        grip.pressures.append(self.last_pressure[1])
        if now - grip.settled_at >= self.options.pressure_window:
            p = np.array(grip.pressures)
            self.pressure = PressureStats(
                len(p), float(p.min()), float(p.max()), float(p.mean()), grip.force
            )
            # The squeeze is settled: stop watching at the sensor's rate (the
            # force no longer rises; re-armed by the next close).
            self._watch_pressure(None)
            self._event(
                "pressure",
                f"holding at {self.pressure.mean / 1000:.1f} kPa "
                f"({self.pressure.min / 1000:.1f}-{self.pressure.max / 1000:.1f} kPa, "
                f"{len(p)} readings)",
            )

    def _watch_pressure(self, max_pa: float | None) -> None:
        if self.cell.tactile is not None:
            self.cell.tactile.watch(max_pa)

    # ------------------------------------------------------------------ results
    def taught(self, notes: list[str]) -> tuple[ObjectType, GraspParams | None, tuple | None]:
        """The object type taught and its grasp / placement blocks from the keyframes."""
        if self.grasp_object is None:
            raise TeachError("nothing taught yet: capture the grasp keyframes first")
        otype = self.objects[self.grasp_object.split("#")[0]]
        grasp = None
        if all(k in self.keyframes for k in B.GRASP_KEYFRAMES):
            if self.pressure is None:
                raise TeachError("no pressure reading: close the gripper on the object and hold")
            grasp = grasp_params(
                self.keyframes,
                otype,
                self.pressure,
                force=self.pressure.force or self._force_for(otype.name),
                closing_speed=self.options.closing_speed,
                notes=notes,
            )
        place = None
        if all(k in self.keyframes for k in B.PLACE_KEYFRAMES):
            assert self.place_target is not None
            target_type = self.place_target.split("#")[0]
            place = (
                target_type,
                place_params(
                    self.keyframes,
                    self.objects[target_type],
                    release_width=self.release_width,
                    notes=notes,
                ),
            )
        if grasp is None and place is None:
            raise TeachError(f"keyframes missing: {', '.join(self.missing())}")
        return otype, grasp, place

    def provenance(self) -> Provenance:
        when = self._wall_clock().replace(microsecond=0).isoformat().replace("+00:00", "Z")
        return Provenance(
            taught_at=when, demonstration=self.demonstration_id or None, by="pbd teach"
        )

    def save(self) -> SaveResult:
        """Check and write the taught blocks into the object library (atomic).

        Raises :class:`TeachError` (nothing to save), :class:`TeachRejected`
        (the frame rules refuse it; the file is untouched) or ValueError.
        """
        if self.library is None:
            raise TeachError("no object library given to save into")
        notes: list[str] = []
        otype, grasp, place = self.taught(notes)
        problem = grasp and pressure_problem(otype, self.pressure.max, grasp.gripper.force)
        if problem:
            raise TeachError(f"not saved: {problem}")
        warnings = save_taught(
            self.library, otype, grasp=grasp, place=place, provenance=self.provenance()
        )
        update: dict = {}
        if grasp is not None:
            update["grasp"] = grasp
        if place is not None:
            update["place_on"] = {**otype.place_on, place[0]: place[1]}
        self.objects[otype.name] = otype.model_copy(update=update)
        for note in notes:
            self._event("aligned", note)
        what = " and ".join(
            [*(["grasp"] if grasp else []), *([f"place on {place[0]}"] if place else [])]
        )
        self._event("saved", f"{otype.name}: {what} saved into {self.library.name}")
        return SaveResult(otype.name, grasp, place, notes, warnings)

    # ------------------------------------------------------------------ events
    def _teleop_event(self, event: TeleopEvent) -> None:
        self._event(event.kind, event.message)

    def _event(self, kind: str, message: str) -> None:
        ev = OperatorEvent(self.cell.clock.now(), kind, message)
        self.events.append(ev)
        log.info("teach %s: %s", kind, message)
        for listener in self.listeners:
            listener(ev)
