"""The top-level file models: task files and object library files."""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal

from pydantic import Discriminator, Field, Tag

from pbd.dsl.geometry_types import Pose, Strict
from pbd.dsl.objects import ObjectsInclude, ObjectType
from pbd.dsl.rules import FrameRules
from pbd.dsl.steps import STEP_TYPES, Step

SCHEMA_VERSION = 1


def _object_entry_kind(value: object) -> str:
    # Tags are class names: pydantic puts them in error locations, and a tag
    # equal to a field name ("include") would be mistaken for that field.
    if isinstance(value, dict):
        return "ObjectsInclude" if "include" in value else "ObjectType"
    return "ObjectsInclude" if isinstance(value, ObjectsInclude) else "ObjectType"


ObjectEntry = Annotated[
    Annotated[ObjectType, Tag("ObjectType")] | Annotated[ObjectsInclude, Tag("ObjectsInclude")],
    Discriminator(_object_entry_kind),
]


class JointConfiguration(Strict):
    """A named arm configuration."""

    joints: list[float] = Field(min_length=1, description="joint positions, rad")


class DocumentBase(Strict):
    schema_: str | None = Field(None, alias="$schema", description="JSON Schema of this file")
    schema_version: Literal[1] = Field(description="version of the file format")
    description: str = ""
    frame_rules: FrameRules = Field(
        default_factory=FrameRules, description="bounds of the grasp/place frame checks"
    )


class ObjectLibrary(DocumentBase):
    """A reusable set of object types (taught once, shared by tasks)."""

    kind: Literal["objects"] = "objects"
    objects: list[ObjectEntry] = Field(min_length=1)


class TaskFile(DocumentBase):
    """A task: objects, named poses and configurations, and the steps to run."""

    kind: Literal["task"] = "task"
    name: str = Field(min_length=1)
    objects: list[ObjectEntry] = Field(default_factory=list)
    poses: dict[str, Pose] = Field(default_factory=dict, description="named poses")
    configurations: dict[str, JointConfiguration] = Field(
        default_factory=dict,
        description="task-specific named joint configurations (they override the cell's)",
    )
    steps: list[Step] = Field(min_length=1)

    step_types: ClassVar[tuple[str, ...]] = STEP_TYPES
    """The step types this model accepts (a registry's task model lists its own)."""
