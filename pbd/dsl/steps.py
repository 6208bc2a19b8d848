"""Task steps: the parameterized primitives and the composites that sequence them.

Every step is a JSON object whose ``type`` selects the model. Each model is
followed by its :class:`~pbd.dsl.step_registry.StepKind`: its label, the
references it holds, its own checks and the frames it asks reachability to
prove; :data:`BUILTIN_STEPS` gathers them and the ``Step`` union derives from
it. Object
references (``ObjectRef``) are an object type name (``wafer_tray``: whichever
instance is selected), an instance (``wafer_tray#3``: the one carrying tag 3)
or a for-each variable (``$tray``).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from typing import Annotated, Literal

from pydantic import Field, model_validator

from pbd.dsl.geometry_types import FRAME_PATTERN, Point, Pose, Strict
from pbd.dsl.step_registry import (
    ChildField,
    ReachScene,
    ReachTarget,
    Reference,
    StepCheck,
    StepKind,
    StepModels,
    StepRegistry,
    step_union,
)

ObjectRef = Annotated[
    str,
    Field(
        pattern=FRAME_PATTERN,
        description="object type name, TYPE#TAG_ID instance, or $variable of a ForEach",
    ),
]


BLEND = 0.03
"""How far before a via-point (m) a step's motion may by default be left for the next
step's, without the arm stopping there (as a UR program's blend radius)."""
MAX_BLEND = 0.1
"""The largest blend a step may ask for, m."""


class Tolerance(Strict):
    """When a motion counts as arrived."""

    position: float = Field(0.0005, gt=0, description="metres")
    orientation: float = Field(0.005, gt=0, description="radians")


class StepBase(Strict):
    name: str | None = Field(None, description="label shown in progress and reports")


class Move(StepBase):
    """Move the TCP or the joints: exactly one of configuration, joints, pose, to."""

    type: Literal["Move"]
    configuration: str | None = Field(
        None, description="named joint configuration: the task's own, else the cell's"
    )
    joints: list[float] | None = Field(None, min_length=1, description="joint positions, rad")
    pose: Pose | None = Field(None, description="TCP pose in any frame, objects' included")
    to: str | None = Field(None, description="named pose of the task")
    speed: float = Field(
        1.0,
        gt=0,
        le=1,
        description="fraction of the cell's motion limits (speed, acceleration and jerk alike)",
    )
    tolerance: Tolerance = Field(default_factory=Tolerance)
    blend: float = Field(
        BLEND,
        ge=0,
        le=MAX_BLEND,
        description="how far before its target (m) the arm may leave the motion for the "
        "next step's transfer without stopping there; 0: it stops",
    )
    timeout: float = Field(15.0, gt=0, description="seconds before the step fails")

    @model_validator(mode="after")
    def _one_target(self) -> Move:
        given = [
            k for k in ("configuration", "joints", "pose", "to") if getattr(self, k) is not None
        ]
        if len(given) != 1:
            found = ", ".join(given) if given else "none"
            raise ValueError(
                f"Move needs exactly one target of configuration, joints, pose, to; found {found}"
            )
        return self


def _move_references(step: Move) -> list[Reference]:
    # A configuration the task does not define is the cell's: checked with --cell.
    refs = []
    if step.to is not None:
        refs.append(Reference("named_pose", ("to",), step.to))
    if step.pose is not None:
        refs.append(Reference("frame", ("pose", "frame"), step.pose.frame))
    if step.configuration is not None:
        refs.append(Reference("configuration", ("configuration",), step.configuration))
    if step.joints is not None:
        refs.append(Reference("joints", ("joints",), step.joints))
    return refs


MOVE = StepKind(
    Move,
    behaviour="pbd.bt.primitives.move:MoveBehaviour",
    detail=lambda step: step.configuration or step.to or ("joints" if step.joints else "pose"),
    references=_move_references,
    example={"type": "Move", "configuration": "home"},
)


class Grasp(StepBase):
    """Pre-grasp at the perceived object, approach, close, verify, retreat to post-grasp."""

    type: Literal["Grasp"]
    object: ObjectRef
    force: float | None = Field(None, gt=0, description="override of the taught force, N")
    blend: float = Field(
        BLEND,
        ge=0,
        le=MAX_BLEND,
        description="how far before the post-grasp (m) the arm may leave the retreat for the "
        "next step's transfer without stopping there; 0: it stops",
    )
    timeout: float = Field(30.0, gt=0, description="seconds before the step fails")


def _check_grasp(c: StepCheck) -> None:
    otype = c.object("object")
    if otype is not None and otype.grasp is None:
        message = f"object type {otype.name!r} has no taught grasp"
        c.report("error", "no-grasp", message, ("object",))


def _reach_grasp(step: Grasp, scene: ReachScene, scope: Mapping[str, str]):
    grasp = scene.object_type(step.object, scope).grasp
    for instance, world_T_obj in scene.candidates(step.object, scope):
        for name in ("pre_grasp", "grasp", "post_grasp"):
            tcp = world_T_obj @ getattr(grasp, name).matrix()
            yield ReachTarget(("object",), f"{name} of {instance}", tcp)


GRASP = StepKind(
    Grasp,
    behaviour="pbd.bt.primitives.grasp:GraspBehaviour",
    detail=lambda step: step.object,
    references=lambda step: [Reference("object", ("object",), step.object)],
    check=_check_grasp,
    reach=_reach_grasp,
    example={"type": "Grasp", "object": "wafer_tray#3"},
)


class Place(StepBase):
    """Pre-place, place, open, post-place; then check where the object came to rest."""

    type: Literal["Place"]
    object: ObjectRef = Field(description="the held object")
    on: ObjectRef | None = Field(None, description="target object (its type selects place_on)")
    at: str | None = Field(None, description="named pose on the table (uses place_on.table)")
    stack: bool = Field(
        False, description="place on top of whatever is already stacked on the target"
    )
    timeout: float = Field(30.0, gt=0, description="seconds before the step fails")

    @model_validator(mode="after")
    def _one_target(self) -> Place:
        if (self.on is None) == (self.at is None):
            raise ValueError("Place needs exactly one of 'on' (an object) or 'at' (a named pose)")
        if self.stack and self.on is None:
            raise ValueError("'stack' applies to 'on' targets only")
        return self


def _place_references(step: Place) -> list[Reference]:
    refs = [Reference("object", ("object",), step.object)]
    if step.on is not None:
        refs.append(Reference("object", ("on",), step.on))
    if step.at is not None:
        refs.append(Reference("named_pose", ("at",), step.at))
    return refs


def _check_place(c: StepCheck) -> None:
    step: Place = c.step
    held = c.object("object")
    if step.on is not None:
        target = c.object("on")
        if held is None or target is None:
            return
        needed = [target.name]
        if step.stack and held.name not in needed:
            needed.append(held.name)
        for kind in needed:
            if kind not in held.place_on:
                c.report(
                    "error",
                    "no-placement",
                    f"object type {held.name!r} has no taught placement on "
                    f"{kind!r} (place_on has: {', '.join(held.place_on) or 'none'})",
                    ("on",),
                )
    elif held is not None and "table" not in held.place_on:
        c.report(
            "error",
            "no-placement",
            f"object type {held.name!r} has no taught placement on 'table'"
            " (needed to place at a named pose)",
            ("at",),
        )


def _reach_place(step: Place, scene: ReachScene, scope: Mapping[str, str]):
    """Pre/at/post place on every candidate target, at every level of a stack."""
    if step.on is None:
        return
    held = scene.object_type(step.object, scope)
    obj_T_tcp = held.grasp.grasp.matrix()
    levels = len(scene.candidates(step.object, scope)) if step.stack else 1
    for target, world_T_target in scene.candidates(step.on, scope):
        base, key = world_T_target, target.split("#")[0]
        for level in range(max(levels, 1)):
            params = held.place_on.get(key)
            if params is None:
                break
            for name in ("pre_place", "place", "post_place"):
                tcp = base @ getattr(params, name).matrix() @ obj_T_tcp
                where = f"{name} on {target}" + (f" (stack level {level + 1})" if level else "")
                yield ReachTarget(("on",), where, tcp)
            base, key = base @ params.place.matrix(), held.name


PLACE = StepKind(
    Place,
    behaviour="pbd.bt.primitives.place:PlaceBehaviour",
    detail=lambda step: f"{step.object} {'on ' + step.on if step.on else 'at ' + str(step.at)}",
    references=_place_references,
    check=_check_place,
    reach=_reach_place,
    example={"type": "Place", "object": "$tray", "on": "stack_plate", "stack": True},
)


class LookAt(StepBase):
    """Point the camera's optical axis at a point or an object."""

    type: Literal["LookAt"]
    object: ObjectRef | None = None
    point: Point | None = None
    distance: float = Field(0.4, gt=0, description="camera-to-target distance, m")
    timeout: float = Field(10.0, gt=0, description="seconds before the step fails")

    @model_validator(mode="after")
    def _one_target(self) -> LookAt:
        if (self.object is None) == (self.point is None):
            raise ValueError("LookAt needs exactly one of 'object' or 'point'")
        return self


def _look_at_references(step: LookAt) -> list[Reference]:
    if step.object is not None:
        return [Reference("object", ("object",), step.object)]
    return [Reference("frame", ("point", "frame"), step.point.frame)]


LOOK_AT = StepKind(
    LookAt,
    behaviour="pbd.bt.primitives.look_at:LookAtBehaviour",
    detail=lambda step: step.object or "point",
    references=_look_at_references,
    example={"type": "LookAt", "object": "wafer_tray"},
)


class Perceive(StepBase):
    """Update the scene memory; fail when the required objects are not found in time."""

    type: Literal["Perceive"]
    objects: list[ObjectRef] = Field(
        default_factory=list, description="what to look for; empty means every task object"
    )
    require: Literal["all", "any", "none"] = Field(
        "all", description="all / any of the listed objects must be found; none never fails"
    )
    min_count: int = Field(1, ge=0, description="instances per listed type that count as found")
    min_confidence: float = Field(0.5, ge=0, le=1, description="scene-memory confidence needed")
    timeout: float = Field(2.0, gt=0, description="seconds of looking before failing")


PERCEIVE = StepKind(
    Perceive,
    behaviour="pbd.bt.primitives.perceive:PerceiveBehaviour",
    detail=lambda step: ", ".join(step.objects) or "all",
    references=lambda step: [
        Reference("object", ("objects", i), ref) for i, ref in enumerate(step.objects)
    ],
    example={"type": "Perceive", "objects": ["wafer_tray", "stack_plate"]},
)


class Wait(StepBase):
    """Wait a fixed time (e.g. for a machine cycle)."""

    type: Literal["Wait"]
    duration: float = Field(ge=0, description="seconds")


WAIT = StepKind(
    Wait,
    behaviour="pbd.bt.primitives.wait:WaitBehaviour",
    detail=lambda step: f"{step.duration:g} s",
    example={"type": "Wait", "duration": 2.5},
)


class Confirm(StepBase):
    """Wait for the operator to confirm before continuing."""

    type: Literal["Confirm"]
    message: str = Field(min_length=1, description="what the operator is asked")
    timeout: float | None = Field(
        None, gt=0, description="seconds of wall time (paused time excluded); null waits forever"
    )


CONFIRM = StepKind(
    Confirm,
    behaviour="pbd.bt.primitives.wait:ConfirmBehaviour",
    detail=lambda step: "operator",
    example={"type": "Confirm", "message": "Is the tray loaded?"},
)


class Sequence(StepBase):
    """Run steps in order; fail at the first failure (finished steps are not redone)."""

    type: Literal["Sequence"]
    steps: list[Step] = Field(min_length=1)


SEQUENCE = StepKind(
    Sequence,
    behaviour="pbd.bt.composites:build_sequence",
    children=(ChildField("steps"),),
    example={"type": "Sequence", "steps": [{"type": "Wait", "duration": 1}]},
)


class Retry(StepBase):
    """Run the steps again from the start when they fail, up to ``count`` attempts."""

    type: Literal["Retry"]
    count: int = Field(3, ge=1, description="attempts in all")
    steps: list[Step] = Field(min_length=1)


RETRY = StepKind(
    Retry,
    behaviour="pbd.bt.composites:build_retry",
    detail=lambda step: f"x{step.count}",
    children=(ChildField("steps"),),
    example={"type": "Retry", "count": 2, "steps": [{"type": "Grasp", "object": "wafer_tray"}]},
)


class Fallback(StepBase):
    """Try alternatives in order until one succeeds."""

    type: Literal["Fallback"]
    alternatives: list[Step] = Field(min_length=1)


def _check_fallback(c: StepCheck) -> None:
    if len(c.step.alternatives) == 1:
        c.report(
            "warning",
            "single-alternative",
            "Fallback with one alternative never falls back",
            ("alternatives",),
        )


FALLBACK = StepKind(
    Fallback,
    behaviour="pbd.bt.composites:build_fallback",
    children=(ChildField("alternatives", alternatives=True),),
    check=_check_fallback,
    example={"type": "Fallback", "alternatives": [{"type": "Wait", "duration": 1}]},
)


class Repeat(StepBase):
    """Run the steps ``count`` times."""

    type: Literal["Repeat"]
    count: int = Field(ge=1)
    steps: list[Step] = Field(min_length=1)


REPEAT = StepKind(
    Repeat,
    behaviour="pbd.bt.composites:build_repeat",
    detail=lambda step: f"x{step.count}",
    children=(ChildField("steps"),),
    example={"type": "Repeat", "count": 3, "steps": [{"type": "Wait", "duration": 1}]},
)


class ForEach(StepBase):
    """Run the steps once per perceived instance of an object type, bound to ``$as``."""

    type: Literal["ForEach"]
    object: str = Field(pattern=r"^[A-Za-z_][A-Za-z0-9_\-]*$", description="object type name")
    as_: str = Field(
        alias="as", pattern=r"^[A-Za-z_][A-Za-z0-9_]*$", description="variable name, used as $name"
    )
    order: Literal["tag_id", "nearest"] = Field(
        "tag_id", description="instance order: by tag id, or nearest to the TCP first"
    )
    steps: list[Step] = Field(min_length=1)


def _check_for_each(c: StepCheck) -> None:
    if c.step.as_ in c.scope:
        c.report(
            "warning",
            "shadowed-variable",
            f"${c.step.as_} hides the variable of an enclosing ForEach",
            ("as",),
        )


FOR_EACH = StepKind(
    ForEach,
    behaviour="pbd.bt.composites:build_for_each",
    detail=lambda step: f"{step.object} as ${step.as_}",
    references=lambda step: [Reference("object_type", ("object",), step.object)],
    children=(ChildField("steps"),),
    binds=lambda step: {step.as_: step.object},
    check=_check_for_each,
    example={
        "type": "ForEach",
        "object": "wafer_tray",
        "as": "tray",
        "steps": [{"type": "Grasp", "object": "$tray"}],
    },
)


class Include(StepBase):
    """Run the steps of another task file (path relative to this file)."""

    type: Literal["Include"]
    task: str = Field(min_length=1, description="path of a task file")


INCLUDE = StepKind(
    Include,
    behaviour="pbd.bt.composites:build_include",
    detail=lambda step: step.task,
    references=lambda step: [Reference("task", ("task",), step.task)],
    example={"type": "Include", "task": "tasks/go_home.json"},
)


_BUILTIN = (MOVE, GRASP, PLACE, LOOK_AT, PERCEIVE, WAIT, CONFIRM,
            SEQUENCE, RETRY, FALLBACK, REPEAT, FOR_EACH, INCLUDE)  # fmt: skip

Step = step_union(kind.model for kind in _BUILTIN)
"""Any built-in step, selected by its ``type``."""

for _kind in _BUILTIN:
    if _kind.children:
        _kind.model.model_rebuild()

STEP_TYPES = tuple(kind.name for kind in _BUILTIN)


@functools.cache
def builtin_steps() -> StepRegistry:
    """The step types pbd ships (plugins add theirs: :func:`pbd.dsl.step_plugins.installed_steps`).

    A function, not a constant: its task model is :class:`pbd.dsl.files.TaskFile`,
    which imports this module.
    """
    from pbd.dsl.files import TaskFile

    return StepRegistry(_BUILTIN, models=StepModels(Step, TaskFile))
