"""Object types and the primitive parameters taught for them.

Grasp frames are written in the object's frame and place frames in the
target's frame: taught once per object type, they hold wherever the object is
perceived (the paper's 6D-invariant primitives).
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from pbd.dsl.geometry_types import Pose, Strict

TagFamily = Literal[
    "tag36h11", "tag25h9", "tag16h5", "tagCircle21h7", "tagStandard41h12", "tagStandard52h13"
]

NAME_PATTERN = r"^[A-Za-z_][A-Za-z0-9_\-]*$"


class Dimensions(Strict):
    """Bounding box in the object frame: origin at the centre of the bottom face, z up."""

    x: float = Field(gt=0, description="extent along the object's x axis, metres")
    y: float = Field(gt=0, description="extent along the object's y axis, metres")
    z: float = Field(gt=0, description="height along the object's z axis, metres")


class Fragility(Strict):
    """How hard the object may be squeezed."""

    max_contact_pressure: float = Field(gt=0, description="maximum contact pressure, Pa")


class TagFace(Strict):
    """An AprilTag on one face of the object type.

    ``ids`` lists the tag ids that identify instances of this type: instance
    ``TYPE#ID`` carries tag ``ID``. ``pose`` is the tag's frame in the object
    frame (``object_T_tag``), tag z out of the face, x right, y up as printed.
    """

    family: TagFamily = Field("tag36h11", description="AprilTag family")
    size: float = Field(gt=0, description="edge of the tag's black square, metres")
    ids: list[int] = Field(min_length=1, description="tag ids, one per instance")
    pose: Pose = Field(description="object_T_tag, frame must be 'object'")


class GripperSettings(Strict):
    """How the parallel gripper opens and closes on this object."""

    opening_width: float = Field(gt=0, description="finger opening before closing, metres")
    closing_speed: float = Field(0.05, gt=0, description="finger closing speed, m/s")
    force: float = Field(20.0, gt=0, description="grasp force, N")


class PressureRange(Strict):
    """Contact pressure that counts as a stable closure."""

    min: float = Field(ge=0, description="lowest pressure of a stable closure, Pa")
    max: float = Field(gt=0, description="highest pressure of a stable closure, Pa")


class GraspParams(Strict):
    """The taught grasp: three TCP poses in the object's frame and how to close."""

    pre_grasp: Pose = Field(description="object_T_tcp before approaching, frame 'object'")
    grasp: Pose = Field(description="object_T_tcp where the fingers close, frame 'object'")
    post_grasp: Pose = Field(description="object_T_tcp after lifting, frame 'object'")
    gripper: GripperSettings
    pressure: PressureRange
    settle_time: float = Field(
        0.2, ge=0, description="time the pressure must stay in range to count as stable, s"
    )


class PlaceParams(Strict):
    """The taught placement onto one kind of target: object poses in the target's frame.

    Each pose is ``target_T_object`` of the held object; the TCP goes where the
    grasp puts it relative to the object.
    """

    pre_place: Pose = Field(description="target_T_object before descending, frame 'target'")
    place: Pose = Field(description="target_T_object at release, frame 'target'")
    post_place: Pose = Field(
        description="target_T_object the empty gripper retreats to (as if still holding)"
    )
    release_width: float | None = Field(
        None, gt=0, description="finger opening at release, metres (default: grasp opening)"
    )
    settle_time: float = Field(0.2, ge=0, description="wait after opening before retreating, s")
    tolerance: float = Field(
        0.001, gt=0, description="largest accepted distance from the intended rest pose, m"
    )


class Provenance(Strict):
    """Where taught parameters came from."""

    taught_at: str | None = Field(None, description="ISO 8601 time of the demonstration")
    demonstration: str | None = Field(None, description="recording or session id")
    by: str | None = Field(None, description="who taught it")


class ObjectType(Strict):
    """A kind of object the robot handles, with its perception and primitive parameters."""

    name: str = Field(pattern=NAME_PATTERN, description="type name, referenced by steps")
    description: str = ""
    dimensions: Dimensions
    fragility: Fragility | None = None
    tags: list[TagFace] = Field(min_length=1)
    grasp: GraspParams | None = Field(None, description="taught grasp; required to Grasp it")
    place_on: dict[str, PlaceParams] = Field(
        default_factory=dict,
        description=(
            "taught placements keyed by target: an object type name, or 'table' for a named pose"
        ),
    )
    provenance: Provenance | None = None

    @model_validator(mode="after")
    def _distinct_ids(self) -> ObjectType:
        seen: set[tuple[str, int]] = set()
        for face in self.tags:
            for tag_id in face.ids:
                key = (face.family, tag_id)
                if key in seen:
                    raise ValueError(f"tag id {tag_id} ({face.family}) is listed twice")
                seen.add(key)
        return self

    @property
    def instance_tag_ids(self) -> list[int]:
        """Ids that name instances: those of the first tag face."""
        return list(self.tags[0].ids)


class ObjectsInclude(Strict):
    """Reuse object types from a library file (path relative to the including file)."""

    include: str = Field(min_length=1, description="path of an object library file")
