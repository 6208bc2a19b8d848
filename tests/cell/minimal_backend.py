"""A second cell backend written against the cell interface alone (no ``pbd.cell.sim``).

It exists to prove the conformance suite tests the interface rather than the
sim backend's habits: a backend written from :mod:`pbd.cell.interfaces` and
the shared :class:`~pbd.cell.arm_control.ArmController` must pass the same
suite. Everything is kinematic and exact, on its own simulated clock:

- the arm integrates the controller's joint velocities once per control period;
- the gripper's fingers travel at the commanded speed; one box may sit between
  them, and on contact the squeezing force ramps to the commanded force
  (clamped to the limit) at ``force_rate``;
- the tactile pressure is proportional to the squeezing force, and the watch is
  applied in every control step;
- the camera renders the table and the box with :class:`SimCamera`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pbd import geometry
from pbd.cell.arm_control import ArmController
from pbd.cell.interfaces import (
    ArmState,
    CameraMount,
    Frame,
    Goal,
    GripperLimits,
    GripperStatus,
    Progress,
    Table,
)
from pbd.control.robot import RobotModel
from pbd.control.safety import SafetyLimits
from pbd.geometry import Matrix
from pbd.perception.camera import CameraModel
from pbd.perception.sim_camera import SimCamera, SimObject, SimScene, SimTable, TagFace

CONTACT_MARGIN = 0.002
"""How far outside the box the TCP may be and still have the box between the fingers, m."""


@dataclass
class Box:
    """The one object of the cell: a box of ``size`` with its bottom-face centre at ``pose``,
    and the tags printed on it (what the camera can recognise it by)."""

    size: tuple[float, float, float]
    pose: Matrix
    tags: tuple[TagFace, ...] = ()

    def between_fingers(self, world_T_tcp: Matrix) -> bool:
        local = geometry.invert(self.pose) @ np.append(world_T_tcp[:3, 3], 1.0)
        half = np.array(self.size) / 2 + CONTACT_MARGIN
        return bool(np.all(np.abs(local[:2]) <= half[:2])) and (
            -CONTACT_MARGIN <= local[2] <= self.size[2] + CONTACT_MARGIN
        )

    def width_across(self, world_T_tcp: Matrix) -> float:
        """The box's extent along the TCP's closing (y) axis."""
        axis = (geometry.invert(self.pose) @ world_T_tcp)[:3, 1]
        return float(2.0 * np.abs(axis) @ (np.array(self.size) / 2))


class MinimalClock:
    """Simulated time: ``wait(dt)`` runs the whole control periods that fit in ``dt``."""

    def __init__(self, step, period: float) -> None:
        self.period = period
        self._step = step
        self._ticks = 0

    def now(self) -> float:
        return self._ticks * self.period

    def wait(self, dt: float) -> None:
        for _ in range(max(1, round(dt / self.period))):
            self._step(self.period)
            self._ticks += 1


class MinimalArm:
    """Joints that follow the controller's velocities exactly, within the joint limits."""

    def __init__(
        self,
        model: RobotModel,
        world_T_base: Matrix,
        q0: np.ndarray,
        safety: SafetyLimits,
        now,
    ) -> None:
        self.model = model
        self.world_T_base = world_T_base
        self.q = np.array(q0, dtype=float)
        self.dq = np.zeros(model.nq)
        self._now = now
        self.controller = ArmController(model, world_T_base, safety, lambda: (self.q, self.dq))

    @property
    def goal(self) -> Goal | None:
        return self.controller.goal

    def state(self) -> ArmState:
        return ArmState(self._now(), self.q.copy(), self.dq.copy())

    def tcp_pose(self) -> Matrix:
        return self.world_T_base @ self.model.fk(self.q)

    def frame_pose(self, frame: str) -> Matrix:
        return self.world_T_base @ self.model.frame_pose(self.q, frame)

    def set_goal(self, goal: Goal | None) -> None:
        self.controller.set_goal(goal)

    def track(self, target: Matrix, speed: float = 1.0) -> None:
        self.controller.track(target, speed)

    def hold(self) -> None:
        self.controller.hold()

    def progress(self) -> Progress:
        return self.controller.progress()

    def at_rest(self) -> bool:
        return not np.any(self.dq)

    def step(self, dt: float) -> None:
        self.dq = np.asarray(self.controller.step(self.q, self.dq, dt), dtype=float)
        self.q = np.clip(self.q + self.dq * dt, self.model.q_min, self.model.q_max)


class MinimalGripper:
    """Parallel fingers, a force ramp on contact with the box, clamped to the limits."""

    def __init__(self, limits: GripperLimits, box: Box, force_rate: float) -> None:
        self.limits = limits
        self.box = box
        self.force_rate = force_rate
        self.width = limits.max_width
        self.force = 0.0
        self.holding = False
        self._target = limits.max_width
        self._speed = limits.max_speed
        self._force_goal = 0.0
        self._tcp_T_box: Matrix | None = None

    def move(self, width_m: float, speed_mps: float) -> None:
        self._target = float(np.clip(width_m, 0.0, self.limits.max_width))
        self._speed = float(np.clip(speed_mps, 1e-6, self.limits.max_speed))
        self._force_goal = 0.0

    def grasp(self, width_m: float, speed_mps: float, force_n: float) -> None:
        self.move(width_m, speed_mps)
        self._force_goal = float(np.clip(force_n, 0.0, self.limits.max_force))

    def stop(self) -> None:
        self._target = self.width
        self._force_goal = self.force

    def status(self) -> GripperStatus:
        blocked = self.holding and self._target < self.width
        moving = abs(self._target - self.width) > 1e-9 and not blocked
        return GripperStatus(self.width, moving, self.holding, self.force)

    def squeezing(self) -> bool:
        return self.holding and self.force < self._force_goal

    def step(self, dt: float, world_T_tcp: Matrix) -> None:
        if self.holding:
            if self._target > self.width + 1e-9:  # opening: let go, the box drops to the table
                self.holding, self.force, self._tcp_T_box = False, 0.0, None
                self.box.pose = self.box.pose.copy()
                self.box.pose[2, 3] = 0.0
            else:
                ramp = self.force_rate * dt
                self.force += float(np.clip(self._force_goal - self.force, -ramp, ramp))
                self.box.pose = world_T_tcp @ self._tcp_T_box
                return
        delta = self._target - self.width
        self.width += float(np.clip(delta, -self._speed * dt, self._speed * dt))
        if delta < 0 and self._force_goal > 0 and self.box.between_fingers(world_T_tcp):
            across = self.box.width_across(world_T_tcp)
            if self.width <= across:
                self.width, self.holding = across, True
                self._tcp_T_box = geometry.invert(world_T_tcp) @ self.box.pose


class MinimalTactile:
    """Pressure proportional to the squeezing force; the cell applies the watch each step."""

    def __init__(self, gripper: MinimalGripper, pa_per_n: float) -> None:
        self._gripper = gripper
        self.pa_per_n = pa_per_n
        self.limit: float | None = None

    def pressure(self) -> float:
        return self.pa_per_n * self._gripper.force

    def watch(self, max_pa: float | None) -> None:
        self.limit = max_pa


class MinimalCamera:
    """Renders the table and the box from where the arm holds the camera."""

    def __init__(
        self, model: CameraModel, mount: CameraMount, arm: MinimalArm, table: Table, box: Box, now
    ) -> None:
        self.model = model
        self.mount = mount
        self._arm, self._box, self._now = arm, box, now
        self._table = SimTable(0.0, (table.size_x, table.size_y), (table.center_x, table.center_y))
        self._renderer = SimCamera(model)

    def pose(self) -> Matrix:
        return self._arm.frame_pose(self.mount.frame) @ self.mount.frame_T_camera

    def capture(self) -> Frame:
        world_T_camera = self.pose()
        scene = SimScene(self._table, [SimObject(self._box.size, self._box.pose, self._box.tags)])
        return Frame(self._renderer.render(scene, world_T_camera), self._now(), world_T_camera)


class MinimalCell:
    """The cell interface, kinematically simulated, with no ground truth to offer."""

    def __init__(
        self,
        name: str,
        model: RobotModel,
        world_T_base: Matrix,
        q0: np.ndarray,
        *,
        table: Table,
        safety: SafetyLimits,
        gripper: GripperLimits,
        box: Box,
        camera: CameraModel,
        camera_mount: CameraMount,
        control_rate_hz: float = 500.0,
        force_rate: float = 100.0,
        pa_per_n: float = 4000.0,
    ) -> None:
        self.name = name
        self.table = table
        self.safety = safety
        self.truth = None
        self.clock = MinimalClock(self._step, 1.0 / control_rate_hz)
        self.arm = MinimalArm(model, world_T_base, q0, safety, self.clock.now)
        self.gripper = MinimalGripper(gripper, box, force_rate)
        self.tactile = MinimalTactile(self.gripper, pa_per_n)
        self.camera = MinimalCamera(camera, camera_mount, self.arm, table, box, self.clock.now)

    @property
    def robot(self) -> RobotModel:
        return self.arm.model

    def _step(self, dt: float) -> None:
        self.arm.step(dt)
        self.gripper.step(dt, self.arm.tcp_pose())
        limit = self.tactile.limit
        if limit is not None and self.gripper.squeezing() and self.tactile.pressure() > limit:
            self.gripper.stop()

    def recover(self) -> None:
        """A simulated arm never faults: nothing to recover."""

    def close(self) -> None:
        """Nothing to release: no devices, no threads."""
