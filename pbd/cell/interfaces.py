"""The cell interface: all that the engine, teach, the viewer and the CLI know of a cell.

A backend (``sim`` now; ``franka`` and ``ros2`` next) implements these
Protocols and is chosen by name in :mod:`pbd.cell.registry`; nothing above
``pbd.cell`` imports a backend's classes. What decides a step's success is what
these devices sense (arm state, gripper status, camera frames, tactile
pressure); a simulator's ground truth is a declared optional capability
(:class:`GroundTruth`, ``Cell.truth``) that only feeds sim reports and the
viewer, and is ``None`` on a real cell.

Time belongs to the cell: its control loop runs on its own clock (stepped on
simulated time in ``sim``, a wall-clock thread at the robot's rate on a real
arm). Callers command goals, then let time pass with ``cell.clock.wait(dt)``.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from pbd.control.robot import RobotModel
from pbd.control.safety import SafetyLimits
from pbd.devices.gripper import Gripper as DeviceGripper
from pbd.devices.gripper import GripperStatus
from pbd.geometry import Matrix
from pbd.motion.trajectory import JointTrajectory
from pbd.perception.camera import CameraModel

__all__ = [
    "Arm",
    "ArmState",
    "Camera",
    "CameraMount",
    "Cell",
    "Clock",
    "Frame",
    "GoalRejected",
    "Gripper",
    "GripperLimits",
    "GripperStatus",
    "GroundTruth",
    "JointGoal",
    "PoseGoal",
    "Progress",
    "Release",
    "Table",
    "Tactile",
    "TagFaceSpec",
    "TrajectoryGoal",
    "TrueObject",
]


# -- the arm ---------------------------------------------------------------------
@dataclass(frozen=True)
class PoseGoal:
    """Bring the TCP to ``target`` (world frame)."""

    target: Matrix
    position_tolerance: float = 0.0005
    orientation_tolerance: float = 0.005
    speed: float = 1.0


@dataclass(frozen=True)
class JointGoal:
    """Bring the joints to ``q`` (rad)."""

    q: np.ndarray
    tolerance: float = 0.002
    speed: float = 1.0


@dataclass(frozen=True)
class TrajectoryGoal:
    """Follow ``trajectory`` (joint positions and velocities in time) from when it is set:
    a transfer the scene checked, tracked with its velocity as feed-forward."""

    trajectory: JointTrajectory
    position_tolerance: float = 0.0005
    """How close the TCP must come to where the trajectory's end puts it, m (as a pose goal)."""
    orientation_tolerance: float = 0.005
    blend: float = 0.0
    """How far before its end (m) the next motion may take over from this one without the
    arm stopping at the end (a via-point); 0: the arm stops there."""
    follows: tuple[int, float] | None = None
    """(token, t): this motion takes over from the goal with that token at ``t`` seconds on
    its clock (``trajectory`` is that goal's until then, so the clock runs on)."""
    fallback: JointTrajectory | None = None
    """With ``follows``: the same motion from rest at the followed goal's end, what runs
    after it when this goal comes too late to take over (that goal already past ``t``)."""
    token: int = field(default_factory=lambda: next(_TOKENS))
    """Names this goal to a goal that follows it (kept through a pickle to another process)."""


_TOKENS = itertools.count(1)

Goal = PoseGoal | JointGoal | TrajectoryGoal


@dataclass(frozen=True)
class Progress:
    """How far the arm is from its goal."""

    arrived: bool
    position_error: float
    orientation_error: float
    joint_error: float = 0.0
    elapsed: float = 0.0
    """Seconds on a trajectory goal's clock (how far along it the arm is meant to be)."""


@dataclass(frozen=True)
class ArmState:
    """The arm as measured at ``time`` (cell clock): joint positions and velocities."""

    time: float
    q: np.ndarray
    dq: np.ndarray


class GoalRejected(ValueError):
    """A goal the arm refuses before moving (outside the workspace, the joint limits...)."""


@runtime_checkable
class Arm(Protocol):
    """An arm that follows goals under its own control loop, within the safety limits."""

    model: RobotModel
    world_T_base: Matrix

    @property
    def goal(self) -> Goal | None:
        """The goal being followed (None: holding)."""
        ...

    def state(self) -> ArmState:
        """Joint positions and velocities now."""
        ...

    def tcp_pose(self) -> Matrix:
        """world_T_tcp now."""
        ...

    def frame_pose(self, frame: str) -> Matrix:
        """world_T_frame of a frame of the robot model now."""
        ...

    def set_goal(self, goal: Goal | None) -> None:
        """Start a new goal from the current state (no jump); None holds.

        Raises :class:`GoalRejected` for a target outside the workspace box.
        """
        ...

    def track(self, target: Matrix, speed: float = 1.0) -> None:
        """Follow a streamed TCP target (teleoperation) without restarting the controller."""
        ...

    def hold(self) -> None:
        """Controlled stop: decelerate within the limits and hold where it comes to rest."""
        ...

    def progress(self) -> Progress:
        """How far the arm is from its goal, and whether it has arrived and settled."""
        ...

    def at_rest(self) -> bool:
        """Whether every joint has stopped."""
        ...


# -- the gripper -----------------------------------------------------------------
@dataclass(frozen=True)
class GripperLimits:
    """What a gripper can do; commands beyond these are clamped by the gripper."""

    max_width: float
    max_speed: float
    max_force: float
    force_control: bool = True
    """Whether ``grasp`` squeezes with a commanded force (else a fixed force)."""
    object_detection: bool = True
    """Whether ``status().object_detected`` reports contact (else width alone tells)."""


@runtime_checkable
class Gripper(DeviceGripper, Protocol):
    """The drivers' gripper contract (move, grasp, status, stop) plus declared limits."""

    limits: GripperLimits


# -- the camera ------------------------------------------------------------------
@dataclass(frozen=True)
class CameraMount:
    """Where the camera sits: a robot frame and ``frame_T_camera`` (optical frame)."""

    frame: str
    frame_T_camera: Matrix


@dataclass(frozen=True)
class Frame:
    """One camera image with its stamp (cell clock) and the camera's pose at that stamp;
    ``depth``, from a camera that delivers it, aligned to the image: metres along the
    optical axis per pixel, NaN where nothing was measured."""

    image: np.ndarray
    stamp: float
    world_T_camera: Matrix
    depth: np.ndarray | None = None


@runtime_checkable
class Camera(Protocol):
    """A calibrated camera: intrinsics, mount, and frames on demand."""

    model: CameraModel
    mount: CameraMount

    def pose(self) -> Matrix:
        """world_T_camera (optical frame) now."""
        ...

    def capture(self) -> Frame:
        """The next image, with its stamp and the camera pose it was taken from."""
        ...


# -- tactile sensing -------------------------------------------------------------
@runtime_checkable
class Tactile(Protocol):
    """The finger-pad sensor's stream and a pressure watch at the sensor's rate."""

    @property
    def limit(self) -> float | None:
        """The pressure (Pa) above which the gripper is stopped, or None."""
        ...

    def pressure(self) -> float:
        """Peak taxel pressure (Pa) of the latest sample, synchronised to the cell clock."""
        ...

    def watch(self, max_pa: float | None) -> None:
        """Stop squeezing in the sample the pressure exceeds ``max_pa`` (None: no watch).

        The tree ticks ~10x slower than the sensor streams; a fragile part
        needs the cut-off at the sensor's rate, so the cell does it, not the caller.
        """
        ...


# -- time ------------------------------------------------------------------------
@runtime_checkable
class Clock(Protocol):
    """The cell's time: simulated time advances in ``wait``, wall time sleeps."""

    def now(self) -> float:
        """Seconds on the cell's clock."""
        ...

    def wait(self, dt: float) -> None:
        """Let ``dt`` seconds of cell time pass (the control loop runs meanwhile)."""
        ...


# -- geometry the cell file gives and simulators' ground truth -------------------
TABLE_Z = 0.0
"""World height of the table top: the world frame's origin lies on it."""


@dataclass(frozen=True)
class Table:
    """The table top: world z = 0, an axis-aligned rectangle (from the cell file)."""

    size_x: float
    size_y: float
    center_x: float
    center_y: float

    def contains_xy(self, point: np.ndarray) -> bool:
        return (
            abs(point[0] - self.center_x) <= self.size_x / 2
            and abs(point[1] - self.center_y) <= self.size_y / 2
        )


@dataclass(frozen=True)
class TagFaceSpec:
    """A tag printed on an object: id, family, size and ``object_T_tag``."""

    tag_id: int
    family: str
    size: float
    object_T_tag: Matrix


@dataclass(frozen=True)
class TrueObject:
    """An object as a simulator knows it (for reports and drawing, never for decisions)."""

    instance_id: str
    object_type: str
    size: tuple[float, float, float]
    pose: Matrix
    held: bool
    tags: tuple[TagFaceSpec, ...] = ()


@dataclass(frozen=True)
class Release:
    """What happened, in the simulator, when an object was let go."""

    instance_id: str
    rest_pose: Matrix
    resting_on: str | None
    drop_m: float
    fell: bool


@runtime_checkable
class GroundTruth(Protocol):
    """A simulator's knowledge of its world: sim reports and the viewer only."""

    on_release: Callable[[Release], None] | None

    def objects(self) -> list[TrueObject]:
        """Every object of the world now."""
        ...

    def pose(self, instance_id: str) -> Matrix:
        """world_T_object of one instance now."""
        ...


@runtime_checkable
class Cell(Protocol):
    """A work cell: robot model, arm, gripper, camera, tactile sensor and clock."""

    name: str
    arm: Arm
    gripper: Gripper
    camera: Camera
    tactile: Tactile | None
    clock: Clock
    table: Table
    safety: SafetyLimits
    truth: GroundTruth | None

    @property
    def robot(self) -> RobotModel:
        """The arm's kinematic model."""
        ...

    def recover(self) -> None:
        """Clear a fault the robot reported (a real arm's automatic error recovery), so
        a paused run can resume; the arm then holds where it is. Nothing to do on a
        cell whose robot cannot fault."""
        ...

    def close(self) -> None:
        """Release the devices (idempotent)."""
        ...
