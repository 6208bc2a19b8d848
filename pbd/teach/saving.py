"""Saving what was taught: keyframes and the pressure range -> the object's grasp and
placement blocks, checked and written into the object library.

The blocks are built by :mod:`pbd.teach.keyframes`, checked against the frame
rules and written atomically by :func:`pbd.teach.library.save_taught`; the
session's own object types take them at once, so the next demonstration uses
them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

from pbd.dsl.objects import GraspParams, ObjectType, PlaceParams, Provenance
from pbd.teach import buttons as B
from pbd.teach.capture import KeyframeCapture
from pbd.teach.demo import EventLog, TeachError, TeachOptions
from pbd.teach.grip import GripWatcher
from pbd.teach.keyframes import grasp_params, place_params
from pbd.teach.library import Finding, save_taught


@dataclass(frozen=True)
class SaveResult:
    """What :meth:`TeachSession.save` wrote, corrected and warned about."""

    object_type: str
    grasp: GraspParams | None
    place: tuple[str, PlaceParams] | None
    notes: list[str]
    warnings: list[Finding]


class Saver:
    """Turns a session's keyframes and grip into taught blocks and saves them."""

    def __init__(
        self,
        objects: dict[str, ObjectType],
        capture: KeyframeCapture,
        grips: GripWatcher,
        options: TeachOptions,
        events: EventLog,
        *,
        library: Path | None,
        demonstration_id: str,
        wall_clock: Callable[[], datetime],
    ) -> None:
        self.objects = objects
        self.capture = capture
        self.grips = grips
        self.options = options
        self.events = events
        self.library = library
        self.demonstration_id = demonstration_id
        self._wall_clock = wall_clock

    def taught(self, notes: list[str]) -> tuple[ObjectType, GraspParams | None, tuple | None]:
        """The object type taught and its grasp / placement blocks from the keyframes."""
        capture, grips = self.capture, self.grips
        if capture.grasp_object is None:
            raise TeachError("nothing taught yet: capture the grasp keyframes first")
        otype = self.objects[capture.grasp_object.split("#")[0]]
        grasp = None
        if all(k in capture.keyframes for k in B.GRASP_KEYFRAMES):
            if grips.pressure is None:
                raise TeachError("no pressure reading: close the gripper on the object and hold")
            grasp = grasp_params(
                capture.keyframes,
                otype,
                grips.pressure,
                force=grips.grip.force if grips.grip else grips.force_for(otype.name),
                closing_speed=self.options.closing_speed,
                notes=notes,
            )
        place = None
        if all(k in capture.keyframes for k in B.PLACE_KEYFRAMES):
            assert capture.place_target is not None
            target_type = capture.place_target.split("#")[0]
            place = (
                target_type,
                place_params(
                    capture.keyframes,
                    self.objects[target_type],
                    release_width=grips.release_width,
                    notes=notes,
                ),
            )
        if grasp is None and place is None:
            raise TeachError(f"keyframes missing: {', '.join(capture.missing())}")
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
            self.events.emit("aligned", note)
        what = " and ".join(
            [*(["grasp"] if grasp else []), *([f"place on {place[0]}"] if place else [])]
        )
        self.events.emit("saved", f"{otype.name}: {what} saved into {self.library.name}")
        return SaveResult(otype.name, grasp, place, notes, warnings)
