"""Cell files: the robot, its camera, gripper and devices, and for the sim the scene.

One cell file describes one work cell. The ``sim`` backend builds a simulated
cell from it (the scene block says what is on the table); a real backend would
open the device URLs instead. World frame: on the table surface (z = 0, up).
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from pbd.dsl.files import DocumentBase, ObjectEntry
from pbd.dsl.geometry_types import IDENTITY, Pose, Strict, Vector3
from pbd.dsl.gripper_geometry import GripperGeometrySpec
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
    geometry: GripperGeometrySpec | None = Field(
        None, description="shape for clearance checks (default: a Franka Hand)"
    )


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


class CellFile(DocumentBase):
    """A work cell: robot, camera, gripper, devices, backend and (sim) scene."""

    kind: Literal["cell"] = "cell"
    name: str = Field(min_length=1)
    backend: Literal["sim"] = Field("sim", description="sim is the only backend so far")
    robot: RobotSpec = Field(default_factory=RobotSpec)
    camera: CameraSpec
    gripper: GripperSpec = Field(default_factory=GripperSpec)
    tactile: DeviceSpec = Field(default_factory=DeviceSpec)
    haptic: DeviceSpec = Field(default_factory=DeviceSpec)
    objects: list[ObjectEntry] = Field(
        default_factory=list, description="object types of the scene (inline or included)"
    )
    scene: SceneSpec = Field(default_factory=SceneSpec)
    sim: SimSpec = Field(default_factory=SimSpec)
    registrations: dict[str, InputRegistration] = Field(
        default_factory=dict, description="input devices registered to the world, by name"
    )

    @model_validator(mode="after")
    def _distinct_instances(self) -> CellFile:
        seen: set[tuple[str, int]] = set()
        for inst in self.scene.instances:
            key = (inst.type, inst.tag_id)
            if key in seen:
                raise ValueError(f"instance {inst.type}#{inst.tag_id} appears twice in the scene")
            seen.add(key)
        return self
