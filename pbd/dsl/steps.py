"""Task steps: the parameterized primitives and the composites that sequence them.

Every step is a JSON object whose ``type`` selects the model. Object
references (``ObjectRef``) are an object type name (``wafer_tray``: whichever
instance is selected), an instance (``wafer_tray#3``: the one carrying tag 3)
or a for-each variable (``$tray``).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from pbd.dsl.geometry_types import FRAME_PATTERN, Point, Pose, Strict

ObjectRef = Annotated[
    str,
    Field(
        pattern=FRAME_PATTERN,
        description="object type name, TYPE#TAG_ID instance, or $variable of a ForEach",
    ),
]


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
    speed: float = Field(1.0, gt=0, le=1, description="fraction of the maximum TCP speed")
    tolerance: Tolerance = Field(default_factory=Tolerance)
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


class Grasp(StepBase):
    """Pre-grasp at the perceived object, approach, close, verify, retreat to post-grasp."""

    type: Literal["Grasp"]
    object: ObjectRef
    force: float | None = Field(None, gt=0, description="override of the taught force, N")
    timeout: float = Field(30.0, gt=0, description="seconds before the step fails")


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


class Wait(StepBase):
    """Wait a fixed time (e.g. for a machine cycle)."""

    type: Literal["Wait"]
    duration: float = Field(ge=0, description="seconds")


class Confirm(StepBase):
    """Wait for the operator to confirm before continuing."""

    type: Literal["Confirm"]
    message: str = Field(min_length=1, description="what the operator is asked")
    timeout: float | None = Field(
        None, gt=0, description="seconds of wall time (paused time excluded); null waits forever"
    )


class Sequence(StepBase):
    """Run steps in order; fail at the first failure (finished steps are not redone)."""

    type: Literal["Sequence"]
    steps: list[Step] = Field(min_length=1)


class Retry(StepBase):
    """Run the steps again from the start when they fail, up to ``count`` attempts."""

    type: Literal["Retry"]
    count: int = Field(3, ge=1, description="attempts in all")
    steps: list[Step] = Field(min_length=1)


class Fallback(StepBase):
    """Try alternatives in order until one succeeds."""

    type: Literal["Fallback"]
    alternatives: list[Step] = Field(min_length=1)


class Repeat(StepBase):
    """Run the steps ``count`` times."""

    type: Literal["Repeat"]
    count: int = Field(ge=1)
    steps: list[Step] = Field(min_length=1)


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


class Include(StepBase):
    """Run the steps of another task file (path relative to this file)."""

    type: Literal["Include"]
    task: str = Field(min_length=1, description="path of a task file")


Step = Annotated[
    Move
    | Grasp
    | Place
    | LookAt
    | Perceive
    | Wait
    | Confirm
    | Sequence
    | Retry
    | Fallback
    | Repeat
    | ForEach
    | Include,
    Field(discriminator="type"),
]

STEP_TYPES = (
    "Move",
    "Grasp",
    "Place",
    "LookAt",
    "Perceive",
    "Wait",
    "Confirm",
    "Sequence",
    "Retry",
    "Fallback",
    "Repeat",
    "ForEach",
    "Include",
)

for _model in (Sequence, Retry, Fallback, Repeat, ForEach):
    _model.model_rebuild()
