"""Cell files: the robot, its camera, gripper and devices, and for the sim the scene.

One cell file describes one work cell. The ``sim`` backend builds a simulated
cell from it (the scene block says what is on the table); a real backend
(``franka``) connects to the robot its block names and opens the device URLs.
World frame: on the table surface (z = 0, up).

Every number has the range a real cell can have, and fields that depend on each
other are checked together (``pbd.dsl.cell_limits`` says why each limit is where
it is): a cell that validates builds and runs, never crashes or stalls.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache
from importlib.metadata import EntryPoint, entry_points
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, Field, ValidationInfo, field_validator, model_validator

from pbd.dsl import cell_limits as lim
from pbd.dsl.files import DocumentBase, JointConfiguration, ObjectEntry
from pbd.dsl.geometry_types import IDENTITY, Pose, Strict, Vector3
from pbd.dsl.gripper_geometry import GripperGeometrySpec
from pbd.dsl.objects import NAME_PATTERN

WorldPose = Annotated[Pose, AfterValidator(lim.placed(lim.CELL_EXTENT_M, "the world origin"))]
WorldPoint = Annotated[Vector3, AfterValidator(lim.within(lim.CELL_EXTENT_M, "the world origin"))]
TrackedPoint = Annotated[Vector3, AfterValidator(lim.within(lim.CELL_EXTENT_M, "its origin"))]


def _problem(check: Callable[[str], str | None]) -> AfterValidator:
    """A pydantic after-validator of an optional string from a ``value -> problem`` check."""

    def validate(value: str | None) -> str | None:
        problem = None if value is None else check(value)
        if problem is not None:
            raise ValueError(f"{problem}; found {value!r}")
        return value

    return AfterValidator(validate)


def _identity_in(frame: str) -> Pose:
    return Pose.model_validate(
        {"frame": frame, "position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": IDENTITY}
    )


class ToolPose(Pose):
    """A pose in the robot's tool frame (``docs/cells.md``, "The tool frame").

    The tool frame is the ROS-Industrial ``tool0``: origin on the flange face, z out
    of the flange; the same on every built-in robot, so a mount written in it fits
    any of them.
    """

    frame: Literal["tool"] = Field(description="always tool: the flange face, z out of the flange")


FRANKA_HAND_TCP = {
    "frame": "tool",
    "position": {"x": 0.0, "y": 0.0, "z": 0.1034},
    "orientation": {"x": 0.0, "y": 0.0, "z": -0.3826834323650898, "w": 0.9238795325112867},
}
"""The Franka Hand's TCP: 0.1034 m out of the flange, turned -45 deg about z."""


class RobotSpec(Strict):
    """The arm: a built-in model or a URDF, where it stands, where its TCP is."""

    model: str = Field(
        "panda",
        min_length=1,
        description="built-in name (panda, ur5e) or a URDF path (relative to the cell file)",
    )
    tcp_frame: str | None = Field(
        None, min_length=1, description="TCP frame of a URDF (built-ins know theirs)"
    )
    joints: list[Annotated[str, Field(min_length=1)]] | None = Field(
        None, min_length=1, description="arm joints of a URDF, in kinematic order (default: all)"
    )
    base: WorldPose = Field(
        default_factory=lambda: _identity_in("world"),
        description="world_T_base, in 'world', within ±10 m of the origin",
    )
    tcp: ToolPose = Field(
        default_factory=lambda: ToolPose.model_validate(FRANKA_HAND_TCP),
        description="tool_T_tcp of a built-in robot (default Franka Hand); a URDF uses tcp_frame",
    )


DeviceUrl = Annotated[str | None, _problem(lim.device_url_problem)]


class MountCalibration(Strict):
    """The evidence for a camera mount that ``pbd calibrate hand-eye`` measured."""

    method: Literal["tsai", "park", "horaud", "andreff", "daniilidis"] = Field(
        description="the AX = XB solver kept (the one whose mount holds the board stillest)"
    )
    pairs: int = Field(ge=3, le=10000, description="arm pose / board view pairs solved from")
    residual_mm: float = Field(
        ge=0.0,
        le=1000.0,
        description="RMS spread of the board's corners over the pairs under this mount, mm",
    )
    translation_spread_mm: float = Field(
        ge=0.0, le=1000.0, description="RMS spread of the board's position, mm"
    )
    rotation_spread_deg: float = Field(
        ge=0.0, le=180.0, description="RMS spread of the board's orientation, deg"
    )
    calibrated_at: Annotated[str, _problem(lim.iso_time_problem)] = Field(
        description="ISO 8601 time of the calibration"
    )
    source: str = Field(
        min_length=1,
        max_length=500,
        description="where the pairs came from: the arm driven through views, or a folder",
    )


class CameraSpec(Strict):
    """The in-hand camera: pinhole intrinsics (OpenCV convention) and its mount."""

    width: int = Field(
        640,
        ge=64,
        le=8192,
        description=(
            "pixels: the tag detector crashes on images a few pixels across, 64 is the "
            "smallest useful; 8192 is wider than any in-hand sensor; width x height at most "
            "2^24 (16.8 MP)"
        ),
    )
    height: int = Field(480, ge=64, le=8192, description="pixels: 64 to 8192, as the width")
    fx: float = Field(
        600.0,
        ge=1.0,
        le=1e6,
        description="focal length, pixels: the width's field of view must be 1 to 160 deg",
    )
    fy: float = Field(
        600.0,
        ge=1.0,
        le=1e6,
        description="focal length, pixels: the height's field of view must be 1 to 160 deg",
    )
    cx: float = Field(
        319.5,
        ge=-0.5,
        le=8191.5,
        description="principal point x, pixels (pixel centres at integers), inside the image",
    )
    cy: float = Field(239.5, ge=-0.5, le=8191.5, description="principal point y, inside the image")
    distortion: list[float] = Field(
        default_factory=list,
        max_length=14,
        description=(
            "OpenCV k1 k2 p1 p2 [k3 [k4 k5 k6 [s1 s2 s3 s4 [tx ty]]]] (0, 4, 5, 8, 12 or 14 "
            "terms): |k| <= 1000, |p|, |s| <= 0.1, |t| <= 0.5 rad, and the radial part must "
            "map rays one-to-one onto the whole image"
        ),
    )
    mount: Annotated[ToolPose, AfterValidator(lim.placed(lim.MOUNT_REACH_M, "the tool frame"))] = (
        Field(
            description=(
                "tool_T_camera (optical frame: z forward, x right, y down), in 'tool', "
                "within 0.5 m of it"
            )
        )
    )
    device: Annotated[str | None, _problem(lim.camera_device_problem)] = Field(
        None,
        description="real backend: OpenCV device index (0..999), absolute path, stream URL "
        "or realsense://SERIAL",
    )
    depth: bool = Field(
        False,
        description="deliver depth aligned to the image with each frame (the simulated "
        "camera renders it; on the franka backend a realsense:// device measures it)",
    )
    mount_calibration: MountCalibration | None = Field(
        None, description="how the mount was measured (written by `pbd calibrate hand-eye`)"
    )

    @field_validator("height")
    @classmethod
    def _pixels(cls, height: int, info: ValidationInfo) -> int:
        width = info.data.get("width")
        if width is not None and width * height > lim.MAX_PIXELS:
            raise ValueError(
                f"{width} x {height} is {width * height / 1e6:.1f} MP; at most "
                f"{lim.MAX_PIXELS / 1e6:.1f} MP"
            )
        return height

    @field_validator("fx", "fy")
    @classmethod
    def _field_of_view(cls, focal: float, info: ValidationInfo) -> float:
        axis = "x" if info.field_name == "fx" else "y"
        pixels = info.data.get("width" if axis == "x" else "height")
        problem = None if pixels is None else lim.fov_problem(axis, pixels, focal)
        if problem is not None:
            raise ValueError(problem)
        return focal

    @field_validator("cx", "cy")
    @classmethod
    def _principal_point(cls, centre: float, info: ValidationInfo) -> float:
        size = info.data.get("width" if info.field_name == "cx" else "height")
        if size is not None and not -0.5 <= centre <= size - 0.5:
            raise ValueError(
                f"principal point {info.field_name} = {centre:g} px is outside the image "
                f"(-0.5 to {size - 0.5:g})"
            )
        return centre

    @field_validator("distortion")
    @classmethod
    def _lens(cls, coeffs: list[float], info: ValidationInfo) -> list[float]:
        problem = lim.distortion_problem(coeffs)
        intrinsics = [info.data.get(k) for k in ("width", "height", "fx", "fy", "cx", "cy")]
        if problem is None and None not in intrinsics:  # else they have their own errors
            problem = lim.lens_cover_problem(coeffs, lim.corner_radius(*intrinsics))
        if problem is not None:
            raise ValueError(problem)
        return coeffs


class GripperSpec(Strict):
    """A parallel gripper."""

    max_width: float = Field(
        0.08,
        ge=0.001,
        le=0.5,
        description="largest finger opening, m: 1 mm (micro grippers) to 0.5 m (the widest)",
    )
    max_speed: float = Field(
        0.1,
        ge=0.001,
        le=1.0,
        description="finger speed, m/s: parallel grippers close at 0.02-0.3 m/s",
    )
    max_force: float = Field(
        70.0,
        ge=0.1,
        le=1000.0,
        description="grasp force, N: cobot grippers grip with 5-250 N, industrial ones below 1 kN",
    )
    url: DeviceUrl = Field(None, description="real backend: gripper device URL")
    geometry: GripperGeometrySpec | None = Field(
        None, description="shape for clearance checks (default: a Franka Hand)"
    )
    carry_speed: float = Field(
        1.0,
        ge=0.05,
        le=1.0,
        description=(
            "fraction of the TCP limits a held object is moved at (speed, acceleration and "
            "jerk): below 1 for a grip that slips at the full limits (franky-sim's Franka "
            "Hand on a wafer tray: 0.5)"
        ),
    )


class DeviceSpec(Strict):
    """A device opened by URL (``/dev/ttyACM0``, ``socket://host:port``, ``loop://``).

    The sim backend always serves its own device simulators on ptys (their
    readings follow the simulated world) and reads them with the real drivers;
    ``url`` is for real backends.
    """

    url: DeviceUrl = Field(None, description="device URL of a real backend")


class TableSpec(Strict):
    """The table top, centred under the world origin's x/y offset."""

    size_x: float = Field(1.2, ge=0.05, le=10.0, description="m: 5 cm (a fixture) to 10 m")
    size_y: float = Field(0.8, ge=0.05, le=10.0, description="m: 5 cm to 10 m")
    center_x: float = Field(0.45, ge=-10.0, le=10.0, description="m, in world, within ±10 m")
    center_y: float = Field(0.0, ge=-10.0, le=10.0, description="m, in world, within ±10 m")


class InstanceSpec(Strict):
    """An object on the simulated table: its type, the tag it carries, its pose."""

    type: str = Field(pattern=NAME_PATTERN, description="object type name")
    tag_id: int = Field(
        ge=0,
        le=65535,
        description="the instance's tag id (it is TYPE#TAG_ID); AprilTag families have < 65536",
    )
    pose: WorldPose = Field(description="world_T_object, in 'world', within ±10 m of the origin")


# Codes of each family OpenCV ships (an AprilGrid's ids must all exist).
TAG_FAMILY_SIZES = {"tag36h11": 587, "tag36h10": 2320, "tag25h9": 35, "tag16h5": 30}


class CalibrationBoard(Strict):
    """An AprilGrid (``pbd calibrate board``) lying in the simulated scene.

    Only the camera sees it: a thin plate with no physics, so place it where no
    object stands. Its ids must not be ids of the cell's object types.
    """

    rows: int = Field(6, ge=2, le=30, description="tags per column")
    cols: int = Field(6, ge=2, le=30, description="tags per row")
    tag_size: float = Field(
        0.024, ge=0.005, le=0.5, description="black square of one tag, m: 5 mm to 0.5 m"
    )
    spacing: float = Field(
        0.3, ge=0.25, le=2.0, description="gap between tags / tag size (>= 0.25: the white rings)"
    )
    family: Literal["tag36h11", "tag36h10", "tag25h9", "tag16h5"] = Field(
        "tag36h11", description="tag family"
    )
    first_id: int = Field(0, ge=0, description="id of the bottom-left tag; ids run along rows")
    pose: WorldPose = Field(
        description="world_T_board: origin at the bottom-left tag's corner, z out of the face"
    )

    @model_validator(mode="after")
    def _ids_exist(self) -> CalibrationBoard:
        last = self.first_id + self.rows * self.cols - 1
        if last >= TAG_FAMILY_SIZES[self.family]:
            raise ValueError(
                f"ids {self.first_id}..{last} are not all in {self.family} "
                f"(0..{TAG_FAMILY_SIZES[self.family] - 1})"
            )
        return self


class SimSpec(Strict):
    """How the simulation runs."""

    control_rate_hz: float = Field(
        500.0,
        ge=50.0,
        le=2000.0,
        description=(
            "control steps per simulated second: arm interfaces run 125 Hz to 1 kHz; at "
            "2 kHz the sim still runs several times faster than real time"
        ),
    )
    tick_rate_hz: float = Field(
        50.0,
        ge=1.0,
        le=1000.0,
        description="behaviour tree ticks per second, at most the control rate",
    )
    image_noise: float = Field(
        2.0,
        ge=0.0,
        le=50.0,
        description="std of the simulated camera's pixel noise, grey levels: sensors have 1-5",
    )
    image_blur_px: float = Field(
        0.0,
        ge=0.0,
        le=10.0,
        description="Gaussian blur of the simulated camera's images, pixels: defocus is 0-3 px",
    )
    seed: int = Field(0, ge=0, le=2**64 - 1, description="random seed of the simulation, 64-bit")
    camera_mount: (
        Annotated[ToolPose, AfterValidator(lim.placed(lim.MOUNT_REACH_M, "the tool frame"))] | None
    ) = Field(
        None,
        description=(
            "where the simulated camera really sits (tool_T_camera), when camera.mount is "
            "deliberately wrong (hand-eye calibration, mount perturbations); default: "
            "camera.mount"
        ),
    )
    board: CalibrationBoard | None = Field(
        None, description="a calibration board lying in the simulated scene (seen, not touched)"
    )

    @field_validator("tick_rate_hz")
    @classmethod
    def _tick_within_control(cls, tick: float, info: ValidationInfo) -> float:
        control = info.data.get("control_rate_hz")
        if control is not None and tick > control:
            raise ValueError(
                f"the tree ticks at {tick:g} Hz, faster than the control loop "
                f"({control:g} Hz); a tick runs at least one control step"
            )
        return tick


class LoadSpec(Strict):
    """What the arm carries beyond the Hand (libfranka's ``set_load``)."""

    mass: float = Field(ge=0, le=3.0, description="kg (a Franka carries at most 3 kg)")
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

    velocity: float = Field(0.9, gt=0, le=1, description="of the joint velocity limits")
    acceleration: float = Field(0.5, gt=0, le=1, description="of the joint acceleration limits")
    jerk: float = Field(0.5, gt=0, le=1, description="of the joint jerk limits")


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
        20.0, gt=0, le=10000.0, description="robot time without a command before the run fails, ms"
    )
    margins: FrankaMargins = Field(default_factory=FrankaMargins)
    load: LoadSpec | None = Field(None, description="payload beyond the Hand (default: none set)")
    collision: CollisionSpec | None = Field(
        None, description="collision thresholds (default: the robot's own)"
    )


ROS_NAME = r"^[A-Za-z_][A-Za-z0-9_]*$"
ROS_TOPIC = r"^/?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$"


class Ros2GripperSpec(Strict):
    """A gripper whose finger joints two ros2_control forward controllers drive.

    Each finger joint's position is its finger's distance from the centre (the
    Panda's convention): the width is their sum, and a width is commanded as
    ``width / n`` to each of the ``n`` joints, ramped at the commanded speed; the
    grasp force is the finger joints' effort limit.
    """

    controller: str = Field(
        "gripper_controller",
        pattern=ROS_NAME,
        description="forward position controller: commands go to /<controller>/commands",
    )
    effort_controller: str = Field(
        "gripper_effort_controller",
        pattern=ROS_NAME,
        description="forward controller of the fingers' effort limit (the grasp force), N",
    )
    joints: list[Annotated[str, Field(min_length=1)]] = Field(
        default_factory=lambda: ["panda_finger_joint1", "panda_finger_joint2"],
        min_length=1,
        max_length=4,
        description="finger joints in /joint_states, in the controller's command order",
    )
    contact_effort: float = Field(
        1.0,
        gt=0,
        le=1000.0,
        description="finger effort (N, absolute) at and above which stopped fingers hold an object",
    )


class Ros2CameraSpec(Strict):
    """The camera's ROS 2 topics (intrinsics are the cell file's ``camera`` block)."""

    image: str = Field(
        "/camera/image_raw", pattern=ROS_TOPIC, description="sensor_msgs/Image topic"
    )
    camera_info: str = Field(
        "/camera/camera_info", pattern=ROS_TOPIC, description="sensor_msgs/CameraInfo topic"
    )


class Ros2Spec(Strict):
    """The ``ros2`` backend: a ros2_control robot over ROS 2 (DDS), by velocity."""

    domain_id: int | None = Field(
        None, ge=0, le=232, description="DDS domain id (default: ROS_DOMAIN_ID, else 0)"
    )
    node_name: str = Field("pbd", pattern=ROS_NAME, description="pbd's node in the ROS graph")
    joint_states: str = Field(
        "/joint_states", pattern=ROS_TOPIC, description="sensor_msgs/JointState topic"
    )
    controller: str = Field(
        "forward_velocity_controller",
        pattern=ROS_NAME,
        description="forward velocity controller: commands go to /<controller>/commands",
    )
    joints: list[Annotated[str, Field(min_length=1)]] | None = Field(
        None,
        min_length=1,
        max_length=12,
        description="arm joints in the controller's command order (default: the robot model's)",
    )
    control_rate_hz: float = Field(
        500.0,
        ge=10.0,
        le=2000.0,
        description="joint-state rate: one velocity command answers each joint state",
    )
    state_timeout_ms: float = Field(
        100.0,
        gt=0,
        le=10000.0,
        description="wall time without a joint state after which pbd commands zero and fails",
    )
    lockstep: bool = Field(
        False,
        description="the robot is a simulator stepping once per command (never a real robot): "
        "robot time then passes only while pbd's clock waits",
    )
    connect_timeout_s: float = Field(
        10.0, gt=0, le=600.0, description="how long opening the cell waits for the first state"
    )
    gripper: Ros2GripperSpec = Field(default_factory=Ros2GripperSpec)
    camera: Ros2CameraSpec = Field(default_factory=Ros2CameraSpec)


class ObstacleSize(Strict):
    """A box's full lengths along its own axes, m."""

    x: float = Field(ge=0.001, le=10.0, description="m, full length: 1 mm to 10 m")
    y: float = Field(ge=0.001, le=10.0, description="m, full length: 1 mm to 10 m")
    z: float = Field(ge=0.001, le=10.0, description="m, full length: 1 mm to 10 m")


class BoxShape(Strict):
    """A box centred on the obstacle's pose (as URDF and MoveIt place one)."""

    type: Literal["box"] = "box"
    size: ObstacleSize


class CylinderShape(Strict):
    """A cylinder centred on the obstacle's pose, its axis along the pose's z."""

    type: Literal["cylinder"] = "cylinder"
    radius: float = Field(ge=0.001, le=5.0, description="m: 1 mm to 5 m")
    length: float = Field(ge=0.001, le=10.0, description="m, along z: 1 mm to 10 m")


class MeshScale(Strict):
    """Scale of a mesh's coordinates per axis (a mesh drawn in mm has 0.001)."""

    x: float = Field(1.0, ge=1e-4, le=1e3, description="1e-4 to 1000")
    y: float = Field(1.0, ge=1e-4, le=1e3, description="1e-4 to 1000")
    z: float = Field(1.0, ge=1e-4, le=1e3, description="1e-4 to 1000")


class MeshShape(Strict):
    """A mesh file (STL, OBJ or DAE) in the obstacle's frame; checked as its convex hull."""

    type: Literal["mesh"] = "mesh"
    file: str = Field(
        min_length=1,
        pattern=r"(?i)^.+\.(stl|obj|dae)$",
        description="an .stl, .obj or .dae file, relative to the cell file",
    )
    scale: MeshScale = Field(default_factory=MeshScale)


ObstacleShape = Annotated[BoxShape | CylinderShape | MeshShape, Field(discriminator="type")]


class ObstacleSpec(Strict):
    """Static geometry of the cell (a machine, a wall, a shelf): the arm, the gripper and
    what it holds must keep out of it; it carries no tag and is never perceived."""

    name: str = Field(pattern=NAME_PATTERN, description="a name that errors and the viewer show")
    pose: WorldPose = Field(
        description="world_T_shape: for a box or a cylinder its centre; for a mesh its origin"
    )
    shape: ObstacleShape


class SceneSpec(Strict):
    """The table, the objects the simulated cell starts with, and the static obstacles."""

    table: TableSpec = Field(default_factory=TableSpec)
    instances: list[InstanceSpec] = Field(default_factory=list)
    obstacles: list[ObstacleSpec] = Field(
        default_factory=list, description="static geometry the motions keep clear of"
    )


class InputRegistration(Strict):
    """A tracked input device (handheld controller, headset) registered to the world.

    Taken by the 3-point annotation of ``pbd teach``: origin, a point on the x
    axis, a point in the xy plane, touched on marks whose world positions are known.
    """

    world_T_input: WorldPose = Field(
        description="the device's tracking frame in the world, within ±10 m of the origin"
    )
    residual_rms_m: float = Field(
        ge=0.0,
        le=1.0,
        description="RMS miss of the touched points, m, at most the largest (a miss of 1 m is "
        "no registration)",
    )
    residual_max_m: float = Field(ge=0.0, le=1.0, description="largest miss of a touched point, m")
    measured: list[TrackedPoint] = Field(
        min_length=3,
        max_length=3,
        description="touches, input frame: within ±10 m, 50 mm apart or more, not on one line",
    )
    marks: list[WorldPoint] = Field(
        min_length=3,
        max_length=3,
        description="marks, world frame: within ±10 m, 50 mm apart or more, not on one line",
    )
    taught_at: Annotated[str | None, _problem(lim.iso_time_problem)] = Field(
        None, description="ISO 8601 time of the registration"
    )

    @field_validator("residual_max_m")
    @classmethod
    def _max_not_below_rms(cls, largest: float, info: ValidationInfo) -> float:
        rms = info.data.get("residual_rms_m")
        if rms is not None and rms > largest + 1e-6:
            raise ValueError(f"the largest miss ({largest:g} m) is below the RMS miss ({rms:g} m)")
        return largest

    @field_validator("measured", "marks")
    @classmethod
    def _spread(cls, points: list[Vector3]) -> list[Vector3]:
        problem = lim.spread_problem(points)
        if problem is not None:
            raise ValueError(problem)
        return points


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
    max_tcp_jerk: float = Field(
        50.0,
        gt=0,
        le=1000.0,
        description="TCP linear jerk of planned motions, m/s³: 50 reaches 2 m/s² in 40 ms",
    )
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


BACKEND_GROUP = "pbd.backends"
"""The entry-point group backends are installed under (``pbd.cell.registry`` loads them)."""
SHIPPED_BACKENDS = ("sim", "franka", "ros2")


@cache
def backend_entry_points() -> dict[str, EntryPoint]:
    """The installed backends' entry points by name (read once; nothing imported)."""
    return {ep.name: ep for ep in entry_points(group=BACKEND_GROUP)}


def installed_backends() -> tuple[str, ...]:
    """The names of the installed backends."""
    return tuple(sorted(backend_entry_points()))


class CellFile(DocumentBase):
    """A work cell: robot, camera, gripper, devices, backend and (sim) scene."""

    kind: Literal["cell"] = "cell"
    name: str = Field(min_length=1)
    backend: str = Field(
        "sim",
        pattern=NAME_PATTERN,
        description=(
            "which backend runs the cell (an installed one: pbd ships sim, franka and ros2); "
            "its settings are the block of that name, or for another backend its entry "
            "in 'settings'"
        ),
        json_schema_extra={"examples": list(SHIPPED_BACKENDS)},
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
    ros2: Ros2Spec | None = Field(None, description="settings of the ros2 backend")
    settings: dict[str, dict[str, Any]] = Field(
        default_factory=dict,
        description="settings of backends pbd does not ship, under each backend's name",
    )
    safety: SafetySpec = Field(default_factory=SafetySpec)
    registrations: dict[str, InputRegistration] = Field(
        default_factory=dict, description="input devices registered to the world, by name"
    )
    configurations: dict[str, JointConfiguration] = Field(
        default_factory=dict,
        description="named joint configurations of this cell's robot; home defaults to the model's",
    )

    @field_validator("backend")
    @classmethod
    def _installed(cls, name: str) -> str:
        known = installed_backends()
        if name not in known:
            raise ValueError(f"no backend {name!r} is installed (installed: {', '.join(known)})")
        return name

    @model_validator(mode="after")
    def _backend_block(self) -> CellFile:
        if self.backend == "franka" and self.franka is None:
            raise ValueError("backend 'franka' needs a 'franka' block (at least its 'host')")
        if self.backend == "ros2" and self.ros2 is None:
            raise ValueError("backend 'ros2' needs a 'ros2' block ({} for ROS 2's defaults)")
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
