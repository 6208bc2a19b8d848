"""Semantic checks across files: references, includes and taught frames.

A ``Workspace`` reads each file once, resolves object libraries and task
includes (detecting cycles), and checks what the schema cannot: every
reference resolves and every taught frame obeys the frame rules. Each finding
lands in the file it is about, so an error in a library is reported there and
not once per task that uses it.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from pbd.dsl.cell import CellFile
from pbd.dsl.diagnostics import pointer_join
from pbd.dsl.files import ObjectLibrary, TaskFile
from pbd.dsl.frame_checks import check_grasp, check_place
from pbd.dsl.loader import LoadedFile, file_kinds, read_file
from pbd.dsl.objects import ObjectsInclude, ObjectType
from pbd.dsl.step_plugins import installed_steps
from pbd.dsl.step_registry import StepCheck, StepRegistry, StepWalker, Visit
from pbd.files import did_you_mean

ROBOT_FRAMES = ("world", "base", "tcp", "flange")


@dataclass
class ObjectDef:
    """An object type and where it was defined."""

    type: ObjectType
    file: LoadedFile
    pointer: str


@dataclass
class ResolvedTask:
    """A task with its object types and included tasks resolved: what the compiler takes."""

    file: LoadedFile
    task: TaskFile
    objects: dict[str, ObjectDef]
    steps: StepRegistry
    """The step types the task was read with (what the compiler and the checks look up)."""
    includes: dict[str, ResolvedTask] = field(default_factory=dict)
    """Include step pointer -> the included task."""


class Workspace:
    """Reads and checks files; one instance per validation run."""

    def __init__(self, registry: dict | None = None, *, steps: StepRegistry | None = None) -> None:
        """``steps``: the step types tasks may use (default: the built-in and installed ones);
        ``registry``: the file models (default: those of ``steps``)."""
        self.steps = steps if steps is not None else installed_steps()
        self.registry = registry or file_kinds(self.steps)
        self.files: dict[Path, LoadedFile] = {}
        self._checked: set[Path] = set()
        self._objects: dict[Path, dict[str, ObjectDef]] = {}
        self._tasks: dict[Path, ResolvedTask | None] = {}
        self._incomplete: set[Path] = set()  # files with a failed object include

    # -- reading ----------------------------------------------------------------
    def load(self, path: Path, display: str | None = None) -> LoadedFile:
        key = path.resolve()
        if key not in self.files:
            self.files[key] = read_file(path, display or str(path), self.registry)
        return self.files[key]

    def _include(self, owner: LoadedFile, rel: str, pointer: str) -> LoadedFile | None:
        target = owner.path.parent / rel
        try:
            exists = target.is_file()
        except OSError:  # e.g. a name too long for the file system
            exists = False
        if not exists:
            hint = did_you_mean(target, Path(rel))
            owner.diag(
                "error", "include-missing", f"included file {rel!r} does not exist{hint}", pointer
            )
            return None
        # normpath: "examples/cells/../objects/trays.json" reads as examples/objects/trays.json
        display = (
            os.path.normpath(Path(owner.display).parent / rel) if owner.display else str(target)
        )
        return self.load(target, display)

    # -- objects ----------------------------------------------------------------
    def objects_of(self, lf: LoadedFile, chain: tuple[Path, ...] = ()) -> dict[str, ObjectDef]:
        """Every object type visible in a task or library file, includes resolved."""
        key = lf.path.resolve()
        if key in self._objects:
            return self._objects[key]
        model = lf.model
        found: dict[str, ObjectDef] = {}
        if not isinstance(model, (TaskFile, ObjectLibrary, CellFile)):
            return found
        for i, entry in enumerate(model.objects):
            pointer = pointer_join("/objects", i)
            if isinstance(entry, ObjectsInclude):
                lib = self._include(lf, entry.include, pointer_join(pointer, "include"))
                if lib is None:
                    self._incomplete.add(key)
                    continue
                if lib.path.resolve() in (*chain, key):
                    lf.diag(
                        "error",
                        "include-cycle",
                        f"including {entry.include!r} makes a cycle",
                        pointer_join(pointer, "include"),
                    )
                    continue
                if lib.model is not None and not isinstance(lib.model, ObjectLibrary):
                    lf.diag(
                        "error",
                        "include-kind",
                        f"{entry.include!r} is a {lib.kind} file, not an object library",
                        pointer_join(pointer, "include"),
                    )
                    self._incomplete.add(key)
                    continue
                # resolve with the chain before check() caches it without one, so a
                # cycle is caught where it closes and its objects are not added twice
                lib_objects = self.objects_of(lib, (*chain, key))
                if lib.model is None or lib.path.resolve() in self._incomplete:
                    lf.diag(
                        "error",
                        "include-invalid",
                        f"included library {entry.include!r} is invalid (see its own diagnostics)",
                        pointer_join(pointer, "include"),
                    )
                    self._incomplete.add(key)
                self.check(lib)
                for name, odef in lib_objects.items():
                    self._add_object(lf, found, name, odef, pointer)
            else:
                self._add_object(lf, found, entry.name, ObjectDef(entry, lf, pointer), pointer)
        self._objects[key] = found
        return found

    def objects_complete(self, lf: LoadedFile) -> bool:
        """Whether every object include of ``lf`` resolved: if not, a reference to an
        unknown type may be defined in the broken file, and is not reported again."""
        return lf.path.resolve() not in self._incomplete

    @staticmethod
    def _add_object(lf: LoadedFile, found: dict, name: str, odef: ObjectDef, pointer: str) -> None:
        if name in found:
            lf.diag("error", "duplicate-object", f"object type {name!r} is defined twice", pointer)
            return
        for other in found.values():
            ours = {(f.family, i) for f in odef.type.tags for i in f.ids}
            theirs = {(f.family, i) for f in other.type.tags for i in f.ids}
            shared = sorted(i for _, i in ours & theirs)
            if shared:
                lf.diag(
                    "error",
                    "duplicate-tag",
                    f"tag ids {shared} of {name!r} are also used by {other.type.name!r}",
                    pointer,
                )
        found[name] = odef

    def _check_object_frames(self, lf: LoadedFile) -> None:
        model = lf.model
        if not isinstance(model, (TaskFile, ObjectLibrary, CellFile)):
            return
        rules = model.frame_rules
        for i, entry in enumerate(model.objects):
            if not isinstance(entry, ObjectType):
                continue
            base = pointer_join("/objects", i)
            for t, face in enumerate(entry.tags):
                if face.pose.frame != "object":
                    lf.diag(
                        "error",
                        "frame",
                        f"tag pose must be in the 'object' frame, found {face.pose.frame!r}",
                        pointer_join(base, "tags", t, "pose", "frame"),
                    )
            if entry.grasp is not None:
                gp = pointer_join(base, "grasp")
                check_grasp(entry, entry.grasp, rules, _reporter(lf, gp))
            for target, place in entry.place_on.items():
                pp = pointer_join(base, "place_on", target)
                check_place(entry, place, rules, _reporter(lf, pp))

    # -- tasks ------------------------------------------------------------------
    def resolve_task(self, lf: LoadedFile, chain: tuple[Path, ...] = ()) -> ResolvedTask | None:
        """The task with objects and includes resolved, or None if the schema rejected it."""
        key = lf.path.resolve()
        if key in self._tasks:
            return self._tasks[key]
        if not isinstance(lf.model, TaskFile):
            return None
        self._tasks[key] = None  # guards against re-entry while resolving a cycle
        resolved = ResolvedTask(lf, lf.model, self.objects_of(lf), self.steps)
        _StepChecker(self, resolved, (*chain, key)).run()
        self._tasks[key] = resolved
        return resolved

    def check(self, lf: LoadedFile) -> None:
        """Run the semantic checks of a file once (schema-valid files only)."""
        key = lf.path.resolve()
        if key in self._checked or lf.model is None:
            return
        self._checked.add(key)
        self._check_object_frames(lf)
        if isinstance(lf.model, TaskFile):
            self.resolve_task(lf)
        elif isinstance(lf.model, ObjectLibrary):
            self.objects_of(lf)
        elif isinstance(lf.model, CellFile):
            self._check_cell(lf, lf.model)

    def _check_cell(self, lf: LoadedFile, cell: CellFile) -> None:
        """Every scene instance must be of a known type and carry one of its tag ids."""
        objects = self.objects_of(lf)
        for i, inst in enumerate(cell.scene.instances):
            pointer = pointer_join("/scene/instances", i)
            odef = objects.get(inst.type)
            if odef is None:
                if self.objects_complete(lf):  # else reported at the failed include
                    known = ", ".join(sorted(objects)) or "none defined"
                    lf.diag(
                        "error",
                        "unknown-object",
                        f"object type {inst.type!r} is not defined (known types: {known})",
                        pointer_join(pointer, "type"),
                    )
            elif inst.tag_id not in odef.type.instance_tag_ids:
                lf.diag(
                    "error",
                    "unknown-instance",
                    f"tag {inst.tag_id} is not one of the ids of {inst.type!r} "
                    f"{odef.type.instance_tag_ids}",
                    pointer_join(pointer, "tag_id"),
                )
            if inst.pose.frame != "world":
                lf.diag(
                    "error",
                    "frame",
                    f"instance poses are written in 'world', found {inst.pose.frame!r}",
                    pointer_join(pointer, "pose", "frame"),
                )


def _reporter(lf: LoadedFile, base: str):
    def report(severity: str, code: str, message: str, suffix: str) -> None:
        lf.diag(severity, code, message, base + suffix)

    return report


class _StepChecker(StepWalker):
    """Checks every reference of a task's steps and runs each step's own check.

    Included tasks are not walked here: each is resolved, and so checked, once.
    """

    into_includes = False

    def __init__(self, ws: Workspace, resolved: ResolvedTask, chain: tuple[Path, ...]) -> None:
        self.ws = ws
        self.rt = resolved
        self.lf = resolved.file
        self.chain = chain
        self.used: set[str] = set()
        self.complete = ws.objects_complete(resolved.file)

    def run(self) -> None:
        task = self.rt.task
        for name, pose in task.poses.items():
            self.frame(pose.frame, {}, pointer_join("/poses", name, "frame"))
        self.walk(self.rt)
        for name, odef in self.rt.objects.items():
            if name not in self.used and odef.file is self.lf:
                self.lf.diag(
                    "warning",
                    "unused-object",
                    f"object type {name!r} is not used by any step",
                    odef.pointer,
                )

    # -- references -------------------------------------------------------------
    def object_type(self, ref: str, scope: Mapping[str, str], pointer: str) -> ObjectDef | None:
        """The object type a reference denotes, or a located error."""
        if ref.startswith("$"):
            var = ref[1:]
            if var not in scope:
                bound = ", ".join(f"${v}" for v in scope) or "none"
                self.lf.diag(
                    "error",
                    "unbound-variable",
                    f"variable {ref} is not bound by an enclosing ForEach (bound here: {bound})",
                    pointer,
                )
                return None
            type_name = scope[var]
        else:
            type_name, _, tag = ref.partition("#")
            odef = self.rt.objects.get(type_name)
            if odef is not None and tag and int(tag) not in odef.type.instance_tag_ids:
                self.lf.diag(
                    "error",
                    "unknown-instance",
                    f"{ref!r}: tag {tag} is not one of the ids of {type_name!r} "
                    f"{odef.type.instance_tag_ids}",
                    pointer,
                )
        odef = self.rt.objects.get(type_name)
        if odef is None and (ref.startswith("$") or not self.complete):
            return None  # reported at the ForEach, or at the broken include
        if odef is None:
            known = ", ".join(sorted(self.rt.objects)) or "none defined"
            self.lf.diag(
                "error",
                "unknown-object",
                f"object {ref!r} is not defined (known types: {known})",
                pointer,
            )
            return None
        self.used.add(type_name)
        return odef

    def frame(self, frame: str, scope: Mapping[str, str], pointer: str) -> None:
        if frame in ROBOT_FRAMES:
            return
        if frame.startswith("$") or frame.split("#")[0] in self.rt.objects:
            self.object_type(frame, scope, pointer)
            return
        if not self.complete:
            return  # may be an object of the broken include
        self.lf.diag(
            "error",
            "unknown-frame",
            f"frame {frame!r} is neither {', '.join(ROBOT_FRAMES)} nor an object",
            pointer,
        )

    def named(self, table: Mapping, name: str, what: str, pointer: str) -> bool:
        if name in table:
            return True
        known = ", ".join(sorted(table)) or "none defined"
        self.lf.diag(
            "error",
            f"unknown-{what.replace(' ', '-')}",
            f"{what} {name!r} is not defined (known: {known})",
            pointer,
        )
        return False

    # -- steps --------------------------------------------------------------------
    def visit(self, v: Visit) -> None:
        objects: dict[tuple[str | int, ...], ObjectType | None] = {}
        for ref in v.kind.references(v.step):
            pointer = v.at(*ref.at)
            if ref.kind == "object":
                odef = self.object_type(ref.value, v.scope, pointer)
                objects[ref.at] = odef.type if odef is not None else None
            elif ref.kind == "object_type":
                checkable = self.complete or ref.value in self.rt.objects
                if checkable and self.named(self.rt.objects, ref.value, "object type", pointer):
                    self.used.add(ref.value)
            elif ref.kind == "frame":
                self.frame(ref.value, v.scope, pointer)
            elif ref.kind == "named_pose":
                self.named(self.rt.task.poses, ref.value, "named pose", pointer)
            elif ref.kind == "task":
                self.include(ref.value, v.pointer, pointer)
            # configuration, joints: the cell's robot decides (pbd.bt.joint_checks)
        if v.kind.check is not None:

            def report(severity: str, code: str, message: str, at: tuple) -> None:
                self.lf.diag(severity, code, message, v.at(*at))

            v.kind.check(StepCheck(v.step, v.pointer, v.scope, self.rt.task, objects, report))

    def include(self, rel: str, step_pointer: str, pointer: str) -> None:
        sub = self.ws._include(self.lf, rel, pointer)
        if sub is None:
            return
        if sub.path.resolve() in self.chain:
            self.lf.diag("error", "include-cycle", f"including {rel!r} makes a cycle", pointer)
            return
        if sub.model is not None and not isinstance(sub.model, TaskFile):
            self.lf.diag(
                "error", "include-kind", f"{rel!r} is a {sub.kind} file, not a task", pointer
            )
            return
        self.ws._checked.add(sub.path.resolve())
        self.ws._check_object_frames(sub)
        resolved = self.ws.resolve_task(sub, self.chain)
        if resolved is not None:
            self.rt.includes[step_pointer] = resolved
        elif sub.model is not None:
            self.lf.diag("error", "include-cycle", f"including {rel!r} makes a cycle", pointer)
