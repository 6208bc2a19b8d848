"""The registry of step types: each step type declared once, every pass derived from it.

A :class:`StepKind` says everything the language knows about one step type:
its pydantic model, how it is labelled, which references it holds (objects,
frames, named poses, configurations, included tasks), which fields hold child
steps, which for-each variables it binds for them, its own semantic checks and
the TCP frames it asks the reachability check to prove. The behaviour that
runs it is named too (``"module:attribute"`` or the object itself), but the
language never imports it: ``pbd.bt`` resolves it, so ``pbd.dsl`` stays free
of the tree (see ``docs/architecture.md``).

A :class:`StepRegistry` is an immutable set of kinds. From it come the
discriminated ``Step`` union, the task model that validates files, the names
error messages list, and the one walker (:class:`StepWalker`) that the
workspace checks, the compiler, reachability, clearance and the joint checks
all use to visit a task's steps.
"""

from __future__ import annotations

import copy
import functools
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import (
    TYPE_CHECKING,
    Annotated,
    Any,
    ForwardRef,
    Literal,
    Protocol,
    Union,
    get_args,
)

from pydantic import BaseModel, Field, create_model

from pbd.dsl.diagnostics import pointer_join
from pbd.geometry import Matrix

if TYPE_CHECKING:
    from pbd.dsl.files import TaskFile
    from pbd.dsl.objects import ObjectType
    from pbd.dsl.workspace import ResolvedTask

ReferenceKind = Literal["object", "object_type", "frame", "named_pose", "configuration",
                        "joints", "task"]  # fmt: skip
"""What a reference denotes, and so who checks it:

- ``object``: an object reference (``TYPE``, ``TYPE#TAG`` or ``$var``), checked against the
  task's object types and the for-each variables in scope;
- ``object_type``: an object type name;
- ``frame``: the frame a pose or point is written in (robot frames or objects);
- ``named_pose``: a pose of the task's ``poses``;
- ``configuration``, ``joints``: a named configuration or a joint vector, checked against
  the cell's robot (``pbd validate --cell`` and before a run);
- ``task``: the path of an included task file.
"""


@dataclass(frozen=True)
class Reference:
    """One reference a step holds: its kind, where below the step it is, and its value."""

    kind: ReferenceKind
    at: tuple[str | int, ...]
    value: Any


@dataclass(frozen=True)
class ChildField:
    """A field of a composite step that holds child steps.

    ``alternatives``: only one of the children runs, each from the same state
    (a Fallback); otherwise they run in order.
    """

    name: str
    alternatives: bool = False


@dataclass(frozen=True)
class ReachTarget:
    """A TCP pose a step will visit, for the reachability check to prove."""

    at: tuple[str | int, ...]
    """Where below the step's pointer a miss is reported."""
    what: str
    """What the pose is, as the error names it (``pre_grasp of wafer_tray#3``)."""
    world_T_tcp: Matrix


class ReachScene(Protocol):
    """What a step's ``reach`` sees of the cell: the scene's instances and the task's types."""

    def candidates(self, ref: str, scope: Mapping[str, str]) -> list[tuple[str, Matrix]]:
        """(instance id, world_T_object) of every instance ``ref`` could select."""
        ...

    def object_type(self, ref: str, scope: Mapping[str, str]) -> ObjectType:
        """The object type ``ref`` denotes (references are resolved by then)."""
        ...


@dataclass
class StepCheck:
    """What a step's own semantic check gets: the step, its resolved objects, a reporter."""

    step: Any
    pointer: str
    scope: Mapping[str, str]
    task: TaskFile
    objects: dict[tuple[str | int, ...], ObjectType | None]
    """The object type of each ``object`` reference, by its ``at`` (None: unresolved)."""
    report: Callable[[str, str, str, tuple[str | int, ...]], None]
    """``report(severity, code, message, at)``."""

    def object(self, *at: str | int) -> ObjectType | None:
        return self.objects.get(at)


def _no_references(step: Any) -> Iterable[Reference]:
    return ()


def _no_detail(step: Any) -> str:
    return ""


@dataclass(frozen=True)
class StepKind:
    """Everything the language knows of one step type (see the module's docstring)."""

    model: type[BaseModel]
    behaviour: str | object
    """What runs it: ``"module:attribute"`` or the object, resolved by ``pbd.bt.behaviours``."""
    detail: Callable[[Any], str] = _no_detail
    """The label's detail after the type name (``Grasp wafer_tray#2``); see :meth:`label`."""
    references: Callable[[Any], Iterable[Reference]] = _no_references
    children: tuple[ChildField, ...] = ()
    binds: Callable[[Any], Mapping[str, str]] | None = None
    """For-each variables bound for the children: variable -> object type name."""
    check: Callable[[StepCheck], None] | None = None
    reach: Callable[[Any, ReachScene, Mapping[str, str]], Iterable[ReachTarget]] | None = None
    example: Mapping[str, Any] | None = field(default=None, compare=False, hash=False)
    """A small valid step as JSON (tests validate it and label it)."""

    @property
    def name(self) -> str:
        """The ``type`` value that selects this kind in a file."""
        return type_name(self.model)


def type_name(model: type[BaseModel]) -> str:
    """The single literal of a step model's ``type`` field."""
    info = model.model_fields.get("type")
    values = get_args(info.annotation) if info is not None else ()
    if len(values) != 1 or not isinstance(values[0], str):
        raise TypeError(f"step model {model.__name__} needs a field type: Literal['Name']")
    return values[0]


def step_union(models: Iterable[type[BaseModel]]) -> Any:
    """The discriminated union of step models (by their ``type``)."""
    members = tuple(models)
    return Annotated[Union[members], Field(discriminator="type")]  # noqa: UP007


class DuplicateStep(ValueError):
    """Two kinds claim one step type name."""


class StepRegistry:
    """An immutable set of step kinds and what derives from it."""

    def __init__(self, kinds: Iterable[StepKind], *, models: StepModels | None = None) -> None:
        """``models``: the already built models of exactly these kinds (the built-in ones)."""
        self._kinds: dict[str, StepKind] = {}
        for kind in kinds:
            if kind.name in self._kinds:
                raise DuplicateStep(f"step type {kind.name!r} is declared twice")
            self._kinds[kind.name] = kind
        self._models = models

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self._kinds)

    @property
    def kinds(self) -> tuple[StepKind, ...]:
        return tuple(self._kinds.values())

    def kind(self, name: str) -> StepKind:
        return self._kinds[name]

    def of(self, step: Any) -> StepKind:
        """The kind of a step instance."""
        return self._kinds[step.type]

    def with_kinds(self, *kinds: StepKind) -> StepRegistry:
        """This registry plus ``kinds`` (a new registry; this one is unchanged)."""
        if not kinds:
            return self
        return StepRegistry([*self.kinds, *kinds])

    @property
    def models(self) -> StepModels:
        """The Step union and the task model of these kinds (built once per set of kinds)."""
        if self._models is None:
            self._models = _build_models(self.kinds)
        return self._models

    def label(self, step: Any) -> str:
        """``Grasp wafer_tray#2``, ``Move home``, ``ForEach wafer_tray as $tray``..."""
        if step.name:
            return step.name
        return f"{step.type} {self.of(step).detail(step)}".strip()


@dataclass(frozen=True)
class StepModels:
    """The pydantic types a registry derives."""

    step: Any
    """The discriminated union of every step model."""
    task_file: type[TaskFile]
    """The task model whose steps are that union."""


_UNION_NAME = "_RegisteredStep"
"""The forward reference composites are re-typed with (a name no module defines)."""


@functools.cache
def _build_models(kinds: tuple[StepKind, ...]) -> StepModels:
    """Composites and the task model re-typed over the union of ``kinds``.

    The composites are subclasses of the declared models (``isinstance`` holds),
    their child fields re-annotated with the new union; the schema of a task is
    that of the declared models plus the new kinds' own.
    """
    from pbd.dsl.files import TaskFile

    rebuilt: list[type[BaseModel]] = []
    members: list[type[BaseModel]] = []
    for kind in kinds:
        model = kind.model
        if kind.children:
            overrides: dict[str, Any] = {
                c.name: (list[ForwardRef(_UNION_NAME)], copy.copy(model.model_fields[c.name]))
                for c in kind.children
            }
            model = create_model(
                model.__name__, __base__=model, __module__=model.__module__, **overrides
            )
            rebuilt.append(model)
        members.append(model)
    union = step_union(members)
    for model in rebuilt:
        model.model_rebuild(force=True, _types_namespace={_UNION_NAME: union})
    task_file = create_model(
        "TaskFile",
        __base__=TaskFile,
        __module__=TaskFile.__module__,
        steps=(list[union], copy.copy(TaskFile.model_fields["steps"])),
    )
    task_file.step_types = tuple(k.name for k in kinds)
    return StepModels(union, task_file)


# -- walking --------------------------------------------------------------------


@dataclass(frozen=True)
class Visit:
    """One step reached by a walk: where it is and what is in scope there."""

    rt: ResolvedTask
    step: Any
    kind: StepKind
    pointer: str
    scope: Mapping[str, str]

    def at(self, *parts: str | int) -> str:
        """The JSON pointer of a part of this step."""
        return pointer_join(self.pointer, *parts)


class StepWalker:
    """Visits a task's steps depth first and in order, with the for-each variables in scope.

    Each step's kind comes from the registry the task was read with
    (``ResolvedTask.steps``). Subclasses override :meth:`visit` (each step, before
    its children) and, when alternatives need their own state, :meth:`alternatives`.
    ``into_includes``: also walk the steps of included tasks (already resolved by
    the workspace), with an empty scope.
    """

    into_includes = True

    def walk(self, rt: ResolvedTask) -> None:
        self.steps(rt, rt.task.steps, "/steps", {})

    def steps(self, rt: ResolvedTask, steps: list, base: str, scope: Mapping[str, str]) -> None:
        for i, step in enumerate(steps):
            self.step(rt, step, pointer_join(base, i), scope)

    def step(self, rt: ResolvedTask, step: Any, pointer: str, scope: Mapping[str, str]) -> None:
        kind = rt.steps.of(step)
        self.visit(Visit(rt, step, kind, pointer, scope))
        inner = {**scope, **kind.binds(step)} if kind.binds is not None else scope
        for child in kind.children:
            base = pointer_join(pointer, child.name)
            if child.alternatives:
                self.alternatives(rt, getattr(step, child.name), base, inner)
            else:
                self.steps(rt, getattr(step, child.name), base, inner)
        if self.into_includes and pointer in rt.includes:
            sub = rt.includes[pointer]
            self.steps(sub, sub.task.steps, "/steps", {})

    def alternatives(self, rt: ResolvedTask, steps: list, base: str, scope) -> None:
        """Children of which one runs: by default visited like any others."""
        self.steps(rt, steps, base, scope)

    def visit(self, v: Visit) -> None:
        """Called for every step, before its children."""


class _Collector(StepWalker):
    def __init__(self, into_includes: bool) -> None:
        self.into_includes = into_includes
        self.found: list[Visit] = []

    def visit(self, v: Visit) -> None:
        self.found.append(v)


def visits(rt: ResolvedTask, *, into_includes: bool = True) -> Iterator[Visit]:
    """Every step of a task in walk order (for passes that need no per-branch state)."""
    collector = _Collector(into_includes)
    collector.walk(rt)
    return iter(collector.found)


def references(kind: StepKind, step: Any, *kinds: ReferenceKind) -> list[Reference]:
    """The references of ``step`` of the given kinds (all when none given)."""
    return [r for r in kind.references(step) if not kinds or r.kind in kinds]
