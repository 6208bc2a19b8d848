"""Cell files: the robot, its camera, gripper and devices, and for the sim the scene.

One cell file describes one work cell. The ``sim`` backend builds a simulated
cell from it (the scene block says what is on the table); a real backend
(``franka``) connects to the robot its block names and opens the device URLs.
World frame: on the table surface (z = 0, up).
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from pbd.dsl.files import DocumentBase, ObjectEntry
from pbd.dsl.geometry_types import IDENTITY, Pose, Strict, Vector3
from pbd.dsl.objects import NAME_PATTERN


def _identity_in(frame: str) -> Pose:
    return Pose.model_validate(
        {"frame": frame, "position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": IDENTITY}
    )


class RobotSpec(Strict):
    """The arm: a built-in model or a URDF, where it stands, where it rests."""

    model: str = Field("panda", description="built-in name (panda, ur5e) or a URDF path")
    tcp_frame: str | None = Field(None, description="TCP frame of a URDF (built-ins know theirs)")
    joints: list[str] | None = Field(None, description="arm joints of a URDF (default: all)")
    base: Pose = Field(default_factory=lambda: _identity_in("world"), description="world_T_base")
    home: list[float] | None = Field(None, description="home configuration, rad (default: model's)")


class CameraSpec(Strict):
    """The in-hand camera: pinhole intrinsics (OpenCV convention) and its mount."""

    width: int = Field(640, gt=0, description="pixels")
    height: int = Field(480, gt=0, description="pixels")
    fx: float = Field(600.0, gt=0, description="focal length, pixels")
    fy: float = Field(600.0, gt=0, description="focal length, pixels")
    cx: float = Field(319.5, description="principal point x, pixels (pixel centres at integers)")
    cy: float = Field(239.5, description="principal point y, pixels")
    distortion: list[float] = Field(default_factory=list, description="OpenCV k1 k2 p1 p2 [k3]")
    mount: Pose = Field(description="flange_T_camera (optical frame: z forward, x right, y down)")
    device: str | None = Field(None, description="real backend: OpenCV device index or path")


class GripperSpec(Strict):
    """A parallel gripper."""

    max_width: float = Field(0.08, gt=0, description="largest finger opening, m")
    max_speed: float = Field(0.1, gt=0, description="finger speed, m/s")
    max_force: float = Field(70.0, gt=0, description="grasp force, N")
    url: str | None = Field(None, description="real backend: gripper device URL")


class DeviceSpec(Strict):
    """A device opened by URL (``/dev/ttyACM0``, ``socket://host:port``, ``loop://``).

    The sim backend always serves its own device simulators on ptys (their
    readings follow the simulated world) and reads them with the real drivers;
    ``url`` is for real backends.
    """

    url: str | None = Field(None, description="device URL of a real backend")


class TableSpec(Strict):
    """The table top, centred under the world origin's x/y offset."""

    size_x: float = Field(1.2, gt=0, description="m")
    size_y: float = Field(0.8, gt=0, description="m")
    center_x: float = Field(0.45, description="m, in world")
    center_y: float = Field(0.0, description="m, in world")


class InstanceSpec(Strict):
    """An object on the simulated table: its type, the tag it carries, its pose."""

    type: str = Field(pattern=NAME_PATTERN, description="object type name")
    tag_id: int = Field(ge=0, description="the instance's tag id (it is TYPE#TAG_ID)")
    pose: Pose = Field(description="world_T_object")


class SimSpec(Strict):
    """How the simulation runs."""

    control_rate_hz: float = Field(500.0, gt=0, description="control steps per simulated second")
    tick_rate_hz: float = Field(50.0, gt=0, description="behaviour tree ticks per second")
    image_noise: float = Field(
        2.0, ge=0, description="std of the simulated camera's pixel noise, grey levels"
    )
    image_blur_px: float = Field(
        0.0, ge=0, description="Gaussian blur of the simulated camera's images, pixels"
    )
    seed: int = Field(0, description="random seed of the simulation")


class LoadSpec(Strict):
    """What the arm carries beyond the Hand (libfranka's ``set_load``)."""

    mass: float = Field(ge=0, description="kg")
    center_of_mass: Vector3 = Field(description="flange frame, m")
    inertia: list[float] = Field(
        default_factory=lambda: [0.0] * 9,
        min_length=9,
        max_length=9,
        description="inertia about the centre of mass, column-major 3x3, kg·m²",
    )


class CollisionSpec(Strict):
    """Collision thresholds (libfranka's ``set_collision_behavior``): above them, a reflex."""

    torque: list[float] = Field(
        min_length=7, max_length=7, description="joint torque thresholds, N·m (7)"
    )
    force: list[float] = Field(
        min_length=6, max_length=6, description="Cartesian force/torque thresholds, N, N·m (6)"
    )


class FrankaMargins(Strict):
    """Fractions of Franka's published joint limits the command filter keeps to."""

    velocity: float = Field(0.9, gt=0, le=1)
    acceleration: float = Field(0.5, gt=0, le=1)
    jerk: float = Field(0.5, gt=0, le=1)


class FrankaSpec(Strict):
    """The ``franka`` backend: a Franka arm (and Hand) through libfranka."""

    host: str = Field(min_length=1, description="the robot's FCI address (or a simulator's)")
    robot: Literal["fr3", "panda"] = Field(
        "fr3", description="robot generation: which published joint limits apply"
    )
    gripper: bool = Field(True, description="whether a Franka Hand is mounted")
    home_gripper: bool = Field(True, description="home the Hand when the cell opens")
    realtime: Literal["enforce", "ignore"] = Field(
        "enforce", description="enforce on a real robot (RT kernel); ignore for simulators"
    )
    deadline_ms: float = Field(
        20.0, gt=0, description="robot time without a command before the run fails, ms"
    )
    margins: FrankaMargins = Field(default_factory=FrankaMargins)
    load: LoadSpec | None = Field(None, description="payload beyond the Hand (default: none set)")
    collision: CollisionSpec | None = Field(
        None, description="collision thresholds (default: the robot's own)"
    )


class SceneSpec(Strict):
    """What the simulated cell starts with."""

    table: TableSpec = Field(default_factory=TableSpec)
    instances: list[InstanceSpec] = Field(default_factory=list)


class InputRegistration(Strict):
    """A tracked input device (handheld controller, headset) registered to the world.

    Taken by the 3-point annotation of ``pbd teach``: origin, a point on the x
    axis, a point in the xy plane, touched on marks whose world positions are known.
    """

    world_T_input: Pose = Field(description="the device's tracking frame in the world")
    residual_rms_m: float = Field(ge=0, description="RMS miss of the touched points, m")
    residual_max_m: float = Field(ge=0, description="largest miss of a touched point, m")
    measured: list[Vector3] = Field(min_length=3, max_length=3, description="touches, input frame")
    marks: list[Vector3] = Field(min_length=3, max_length=3, description="marks, world frame")
    taught_at: str | None = Field(None, description="ISO 8601 time of the registration")


class SafetySpec(Strict):
    """Limits every TCP motion of a run passes (teleoperation and task goals alike).

    The workspace box is in the world frame; by default it is the table's
    rectangle from the table top (z = 0) up to ``max_height``, so no TCP target
    lies below the table or beside it.
    """

    workspace_min: Vector3 | None = Field(
        None, description="lower corner of the TCP workspace box, world, m (default: the table)"
    )
    workspace_max: Vector3 | None = Field(
        None, description="upper corner of the TCP workspace box, world, m (default: the table)"
    )
    max_height: float = Field(
        1.2, gt=0, le=3.0, description="top of the default workspace box above the table, m"
    )
    max_tcp_speed: float = Field(0.5, gt=0, le=2.0, description="TCP linear speed limit, m/s")
    max_tcp_angular_speed: float = Field(
        2.0, gt=0, le=10.0, description="TCP angular speed limit, rad/s"
    )
    max_tcp_accel: float = Field(2.0, gt=0, le=20.0, description="TCP linear acceleration, m/s²")
    max_tcp_angular_accel: float = Field(
        8.0, gt=0, le=80.0, description="TCP angular acceleration, rad/s²"
    )

    @model_validator(mode="after")
    def _box_ordered(self) -> SafetySpec:
        if (self.workspace_min is None) != (self.workspace_max is None):
            raise ValueError("give both workspace_min and workspace_max, or neither")
        if self.workspace_min is not None and self.workspace_max is not None:
            lo, hi = self.workspace_min.array(), self.workspace_max.array()
            if any(lo >= hi):
                raise ValueError("workspace_min must be below workspace_max on every axis")
        return self


class CellFile(DocumentBase):
    """A work cell: robot, camera, gripper, devices, backend and (sim) scene."""

    kind: Literal["cell"] = "cell"
    name: str = Field(min_length=1)
    backend: Literal["sim", "franka"] = Field(
        "sim", description="which backend runs the cell; its settings are the block of that name"
    )
    robot: RobotSpec = Field(default_factory=RobotSpec)
    camera: CameraSpec
    gripper: GripperSpec = Field(default_factory=GripperSpec)
    tactile: DeviceSpec = Field(default_factory=DeviceSpec)
    haptic: DeviceSpec = Field(default_factory=DeviceSpec)
    objects: list[ObjectEntry] = Field(
        default_factory=list, description="object types of the scene (inline or included)"
    )
    scene: SceneSpec = Field(default_factory=SceneSpec)
    sim: SimSpec = Field(default_factory=SimSpec, description="settings of the sim backend")
    franka: FrankaSpec | None = Field(None, description="settings of the franka backend")
    safety: SafetySpec = Field(default_factory=SafetySpec)
    registrations: dict[str, InputRegistration] = Field(
        default_factory=dict, description="input devices registered to the world, by name"
    )

    @model_validator(mode="after")
    def _backend_block(self) -> CellFile:
        if self.backend == "franka" and self.franka is None:
            raise ValueError("backend 'franka' needs a 'franka' block (at least its 'host')")
        return self

    @model_validator(mode="after")
    def _distinct_instances(self) -> CellFile:
        seen: set[tuple[str, int]] = set()
        for inst in self.scene.instances:
            key = (inst.type, inst.tag_id)
            if key in seen:
                raise ValueError(f"instance {inst.type}#{inst.tag_id} appears twice in the scene")
            seen.add(key)
        return self
