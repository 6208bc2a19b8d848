"""Editing taught frames: re-check a dragged frame with the compiler's rules, save it.

A taught frame is one pose of an object type's grasp (``object_T_tcp``) or
of one of its placements (``target_T_object``). The editor swaps the new
pose into a copy of the type and runs the very checks the compiler runs
(``check_grasp`` / ``check_place`` with the defining file's
``frame_rules``), so the viewer's verdict is the compiler's verdict.

Saving edits the defining JSON file in place of that one pose (the rest of
the file is kept as it is, re-indented), writes it to a temporary file
beside it, validates that file whole with ``validate_paths`` and renames it
over the original only if it is valid: the library on disk is never
half-written and never invalid.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path

from pbd.dsl.diagnostics import Diagnostic
from pbd.dsl.files import DocumentBase
from pbd.dsl.frame_checks import check_grasp, check_place
from pbd.dsl.geometry_types import Pose
from pbd.dsl.objects import ObjectType
from pbd.dsl.rules import FrameRules
from pbd.dsl.validate import FileReport, validate_paths
from pbd.dsl.workspace import ObjectDef
from pbd.files import write_atomic
from pbd.geometry import Matrix

GRASP_KEYS = ("pre_grasp", "grasp", "post_grasp")
PLACE_KEYS = ("pre_place", "place", "post_place")


class _Invalid(Exception):
    """The edited file would not validate (the reports say why)."""


@dataclass(frozen=True)
class FrameRef:
    """One taught frame: ``target`` None means the grasp, else the placement on it."""

    object_type: str
    key: str
    target: str | None = None

    @property
    def label(self) -> str:
        where = "grasp" if self.target is None else f"place on {self.target}"
        return f"{self.object_type} · {where} · {self.key}"

    @property
    def reference_type(self) -> str:
        """The object type whose frame the pose is written in."""
        return self.object_type if self.target is None else self.target


@dataclass(frozen=True)
class FrameIssue:
    """A rule a frame breaks (pointer relative to the object type)."""

    severity: str
    code: str
    message: str
    pointer: str


@dataclass
class SaveResult:
    """What saving did: ``saved`` only when the whole file validated."""

    saved: bool
    issues: list[FrameIssue]
    reports: list[FileReport]
    path: Path


def _round_pose(frame: str, pose: Matrix) -> Pose:
    """The file form of a pose, rounded to µm and 1e-9 so diffs stay readable."""
    p = Pose.from_matrix(frame, pose)
    pos = p.position.model_copy(update={k: round(getattr(p.position, k), 6) for k in "xyz"})
    quat = p.orientation.model_copy(update={k: round(getattr(p.orientation, k), 9) for k in "xyzw"})
    return p.model_copy(update={"position": pos, "orientation": quat})


class FrameEditor:
    """Checks and saves taught frames of the object types the viewer shows."""

    def __init__(self, objects: Mapping[str, ObjectDef]) -> None:
        self.objects: dict[str, ObjectDef] = dict(objects)

    def frames(self) -> list[FrameRef]:
        """Every taught frame of every object type, grasps first."""
        refs = []
        for name, odef in sorted(self.objects.items()):
            if odef.type.grasp is not None:
                refs += [FrameRef(name, key) for key in GRASP_KEYS]
            for target in sorted(odef.type.place_on):
                refs += [FrameRef(name, key, target) for key in PLACE_KEYS]
        return refs

    def current(self, ref: FrameRef) -> Matrix:
        """The frame's taught pose in its reference frame (object or target)."""
        return self._pose_of(self.objects[ref.object_type].type, ref).matrix()

    def rules(self, ref: FrameRef) -> FrameRules:
        model = self.objects[ref.object_type].file.model
        return model.frame_rules if isinstance(model, DocumentBase) else FrameRules()

    def with_pose(self, ref: FrameRef, pose: Matrix) -> ObjectType:
        """A copy of the object type with one frame replaced."""
        otype = self.objects[ref.object_type].type
        if ref.target is None:
            if otype.grasp is None:
                raise ValueError(f"{ref.object_type!r} has no taught grasp")
            grasp = otype.grasp.model_copy(update={ref.key: _round_pose("object", pose)})
            return otype.model_copy(update={"grasp": grasp})
        place = otype.place_on[ref.target]
        new_place = place.model_copy(update={ref.key: _round_pose("target", pose)})
        return otype.model_copy(update={"place_on": {**otype.place_on, ref.target: new_place}})

    def check(self, ref: FrameRef, pose: Matrix) -> list[FrameIssue]:
        """The compiler's findings on the object type with this frame at ``pose``."""
        otype = self.with_pose(ref, pose)
        issues: list[FrameIssue] = []

        def report(severity: str, code: str, message: str, suffix: str) -> None:
            issues.append(FrameIssue(severity, code, message, base + suffix))

        rules = self.rules(ref)
        if ref.target is None:
            base = "/grasp"
            check_grasp(otype, otype.grasp, rules, report)  # type: ignore[arg-type]
        else:
            base = f"/place_on/{ref.target}"
            check_place(otype, otype.place_on[ref.target], rules, report)
        return issues

    def save(self, ref: FrameRef, pose: Matrix) -> SaveResult:
        """Write the frame into its defining file if the file stays valid."""
        odef = self.objects[ref.object_type]
        path = odef.file.path
        issues = self.check(ref, pose)
        if any(i.severity == "error" for i in issues):
            return SaveResult(False, issues, [], path)
        raw = json.loads(path.read_text(encoding="utf-8"))
        entry = _resolve_pointer(raw, odef.pointer)
        block = entry["grasp"] if ref.target is None else entry["place_on"][ref.target]
        frame = "object" if ref.target is None else "target"
        block[ref.key] = _round_pose(frame, pose).model_dump(mode="json", by_alias=True)
        reports: list = []

        def still_valid(tmp: Path) -> None:
            reports.extend(_renamed(r, tmp, path) for r in validate_paths([tmp]))
            if not all(r.valid for r in reports):
                raise _Invalid

        try:
            write_atomic(
                path, json.dumps(raw, indent=2, ensure_ascii=False) + "\n", check=still_valid
            )
        except _Invalid:
            return SaveResult(False, issues, reports, path)
        self.objects[ref.object_type] = replace(odef, type=self.with_pose(ref, pose))
        return SaveResult(True, issues, reports, path)

    def _pose_of(self, otype: ObjectType, ref: FrameRef) -> Pose:
        if ref.target is None:
            if otype.grasp is None:
                raise ValueError(f"{ref.object_type!r} has no taught grasp")
            return getattr(otype.grasp, ref.key)
        return getattr(otype.place_on[ref.target], ref.key)


def _resolve_pointer(doc, pointer: str):
    """The value at an RFC 6901 JSON pointer."""
    node = doc
    for part in pointer.lstrip("/").split("/") if pointer else []:
        part = part.replace("~1", "/").replace("~0", "~")
        node = node[int(part)] if isinstance(node, list) else node[part]
    return node


def _renamed(report: FileReport, tmp: Path, path: Path) -> FileReport:
    """A report on the temporary file, told as a report on the file it replaces."""
    if Path(report.file).resolve() != tmp.resolve():
        return report
    diags: list[Diagnostic] = [replace(d, file=str(path)) for d in report.diagnostics]
    return FileReport(str(path), report.valid, diags)


def object_defs(path: Path) -> dict[str, ObjectDef]:
    """Every object type a cell, task or library file can see, with where it is defined.

    The file must be valid (the caller validates it first); the editor needs
    the defining file and JSON pointer of each type to save into it.
    """
    from pbd.dsl.workspace import Workspace

    ws = Workspace()
    return dict(ws.objects_of(ws.load(path)))
