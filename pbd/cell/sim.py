"""The simulated cell: arm, gripper, camera and world on simulated time.

``advance(dt)`` runs the control steps that fit in ``dt`` of simulated time;
nothing here sleeps, so a run goes as fast as the machine computes (the
engine slows it to wall time with ``--realtime``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from pbd.cell.arm import SimArm
from pbd.cell.camera import RenderedCamera
from pbd.cell.gripper import SimGripper
from pbd.cell.tactile import SimTactile
from pbd.cell.world import Release, SimWorld
from pbd.geometry import Matrix
from pbd.perception.scene_memory import ObjectEstimate, ObjectObservation


@dataclass(frozen=True)
class CameraMount:
    """Where the in-hand camera sits: a robot frame and ``frame_T_camera``."""

    frame: str
    frame_T_camera: Matrix


class SimCell:
    """Everything the engine drives, simulated."""

    def __init__(
        self,
        arm: SimArm,
        gripper: SimGripper,
        world: SimWorld,
        camera_mount: CameraMount,
        camera: RenderedCamera,
        *,
        control_rate_hz: float = 500.0,
        seed: int = 0,
    ) -> None:
        self.arm = arm
        self.gripper = gripper
        self.world = world
        self.camera_mount = camera_mount
        self.camera = camera
        self.control_dt = 1.0 / control_rate_hz
        self.time = 0.0
        self.releases: list[Release] = []
        self.on_release: Callable[[Release], None] | None = None
        self.on_step: Callable[[SimCell], None] | None = None
        """Called after every control step (recorders, tests); must not command the cell."""
        self.pressure_limit: float | None = None
        self.tactile = SimTactile(gripper.squeeze_force, self.now, seed=seed)
        self.tactile.tare(self.advance)

    def now(self) -> float:
        return self.time

    def camera_pose(self) -> Matrix:
        """world_T_camera (optical frame)."""
        return self.arm.frame_pose(self.camera_mount.frame) @ self.camera_mount.frame_T_camera

    def observe(self, priors: Mapping[str, Matrix] | None = None) -> list[ObjectObservation]:
        """What the camera sees now (rendered pixels through the tag detector), in world."""
        return self.camera.observe(self.camera_pose(), self.time, priors)

    def expected_in_view(self, estimates: list[ObjectEstimate]) -> list[str]:
        """Instances the camera should see now if they are where the estimates say."""
        return self.camera.expected_in_view(self.camera_pose(), estimates)

    def limit_pressure(self, max_pa: float | None) -> None:
        """Watch the tactile stream; stop squeezing in the step the pressure exceeds ``max_pa``.

        The behaviour tree ticks ~10x slower than the control loop; a fragile
        part needs the cut-off at the sensor's rate, so the overshoot is at
        most one control step of the force ramp. None removes the limit.
        """
        self.pressure_limit = max_pa

    def advance(self, dt: float) -> None:
        """Run the control steps of ``dt`` seconds of simulated time."""
        steps = max(1, round(dt / self.control_dt))
        for _ in range(steps):
            self.arm.step(self.control_dt)
            tcp = self.arm.tcp_pose()
            self.world.carry(tcp)
            released = self.gripper.step(self.control_dt, tcp)
            if released is not None:
                self.releases.append(released)
                if self.on_release is not None:
                    self.on_release(released)
            self.time += self.control_dt
            limit = self.pressure_limit
            squeezing = limit is not None and self.gripper.squeezing()
            # read at the new instant: that sample already feels this step's force
            if squeezing and self.tactile.pressure(self.time) > limit:
                self.gripper.stop()
            if self.on_step is not None:
                self.on_step(self)
            self.tactile.set_active(self.gripper.moving() or limit is not None, self.time)
        if self.tactile.active:
            # Back-pressure: the simulation never outruns its 1 kHz tactile
            # stream, so every sample of simulated time reaches the driver.
            self.tactile.pressure(self.time)

    def true_pose(self, instance_id: str) -> np.ndarray:
        """Ground truth (sim only): for placement reports, never for control."""
        return self.world.objects[instance_id].pose.copy()

    def contact_pressure(self) -> float:
        """Peak contact pressure the tactile sensor reports now, Pa."""
        return self.tactile.pressure(self.time)

    def close(self) -> None:
        """Stop the device simulators and close their drivers (idempotent)."""
        if self.tactile is not None:
            self.tactile.close()
            self.tactile = None
