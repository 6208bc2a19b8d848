"""The simulated cell: arm, gripper, camera, tactile sensor and world on simulated time.

Its control loop is the project's :class:`~pbd.control.loop.ControlLoop` on a
:class:`~pbd.control.loop.SimulatedClock`: ``clock.wait(dt)`` runs the
control steps that fit in ``dt`` of simulated time and nothing sleeps, so a
run goes as fast as the machine computes (the engine paces it to wall time
with ``--realtime``). Each step: the arm's controller and integration, the
world carried by the TCP, the fingers, the tactile watch at the control rate.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from pbd.cell.interfaces import CameraMount, GripperLimits, Release, Table, TrueObject
from pbd.cell.perturbation import CellPerturbation
from pbd.cell.sim.arm import SimArm
from pbd.cell.sim.camera import RenderedCamera
from pbd.cell.sim.gripper import SimGripper
from pbd.cell.sim.tactile import SimTactile
from pbd.cell.sim.world import SimWorld
from pbd.control.loop import ControlLoop, SimulatedClock
from pbd.control.robot import RobotModel
from pbd.control.safety import SafetyLimits
from pbd.geometry import Matrix
from pbd.perception.camera import CameraModel
from pbd.perception.sim_camera import SimObject as SceneObject


class SimClock:
    """Simulated time: ``wait(dt)`` runs the cell's control loop for ``dt`` seconds.

    Each control step runs ``physics(dt)``, then time moves to the end of the
    period, then ``sense(now)`` reads the devices at that new instant.
    """

    def __init__(
        self,
        physics: Callable[[float], None],
        sense: Callable[[float], None],
        rate_hz: float,
        after_wait: Callable[[], None] = lambda: None,
    ) -> None:
        self.scheduler = SimulatedClock()
        self.period = 1.0 / rate_hz
        self._physics, self._sense, self._after_wait = physics, sense, after_wait
        self._loop = ControlLoop(self._step, rate_hz, self.scheduler, limit_blas_threads=False)
        self._time = 0.0

    def now(self) -> float:
        return self._time

    def wait(self, dt: float) -> None:
        steps = max(1, round(dt / self.period))
        start = self.scheduler.now()
        self._loop.run(steps=steps)
        self.scheduler.sleep_until(start + steps * self.period)
        self._after_wait()

    def idle_until(self, t: float) -> None:
        """Let the idle cell run up to exactly ``t`` (no-op once past it).

        Float times accumulate along a run's history; restarting them from one exact
        value makes runs that got there differently continue bit for bit alike."""
        if self._time >= t:
            return
        steps = int((t - self._time) / self.period) - 1
        if steps > 0:
            self.wait(steps * self.period)
        self.scheduler.sleep_until(t)
        self._time = t

    def _step(self, t: float, _dt: float) -> None:
        self._physics(self.period)
        self._time = t + self.period
        self._sense(self._time)


class SimTruth:
    """The simulator's own knowledge of the world: sim reports and the viewer only."""

    def __init__(self, world: SimWorld) -> None:
        self.world = world
        self.on_release: Callable[[Release], None] | None = None

    def objects(self) -> list[TrueObject]:
        return [self.world.truth(o) for o in self.world.objects.values()]

    def pose(self, instance_id: str) -> Matrix:
        return self.world.objects[instance_id].pose.copy()

    def released(self, release: Release) -> None:
        if self.on_release is not None:
            self.on_release(release)


class SimCell:
    """Everything the engine drives, simulated."""

    def __init__(
        self,
        name: str,
        model: RobotModel,
        world_T_base: Matrix,
        q0: np.ndarray,
        world: SimWorld,
        *,
        gripper: GripperLimits,
        camera: CameraModel,
        camera_mount: CameraMount,
        safety: SafetyLimits,
        true_camera_mount: Matrix | None = None,
        props: Sequence[SceneObject] = (),
        image_noise: float = 0.0,
        image_blur_px: float = 0.0,
        control_rate_hz: float = 500.0,
        seed: int = 0,
        perturbation: CellPerturbation | None = None,
        depth: bool = False,
    ) -> None:
        """``perturbation``: how the truth departs from the calibration (a certification
        trial's draw); the arm, camera, gripper and tactile sensor simulate it. ``depth``:
        the camera's frames carry depth too."""
        p = perturbation or CellPerturbation()
        self.name = name
        self.safety = safety
        self.clock = SimClock(self._physics, self._sense, control_rate_hz, self._wait_tactile)
        self.arm = SimArm(model, world_T_base, q0, safety, self.clock.now)
        self.arm.true_world_T_base = world_T_base @ p.base_error
        self._mount_error = p.camera_mount_error
        self._jitter = 0.0  # none while the tactile sensor is tared (wall-clock-long)
        self._jitter_rng = np.random.default_rng([seed, 1])
        self.world = world
        self.table: Table = world.table
        self.gripper = SimGripper(
            world, gripper, force_scale=p.gripper_force_scale, speed_scale=p.gripper_speed_scale
        )
        self.true_camera_mount = (
            camera_mount.frame_T_camera if true_camera_mount is None else true_camera_mount
        )
        """``frame_T_camera`` the camera renders from (the stated mount unless set)."""
        self.camera = RenderedCamera(
            world, camera, camera_mount, self.camera_pose, self.clock.now,
            render_pose=self.true_camera_pose, props=props,
            noise_sigma=image_noise, blur_sigma_px=image_blur_px, seed=seed,
            exposure=p.exposure, depth=depth,
        )  # fmt: skip
        self.truth = SimTruth(world)
        self.on_step: Callable[[SimCell], None] | None = None
        """Called after every control step (recorders, tests); must not command the cell."""
        self.tactile: SimTactile | None = SimTactile(
            self.gripper.squeeze_force,
            self.clock.now,
            seed=seed,
            extra_noise_pa=p.tactile_extra_noise_pa,
        )
        self.tactile.tare(self.clock.wait)
        if p.start_at_s > 0.0:
            self.clock.idle_until(p.start_at_s)
        self._jitter = p.control_period_jitter

    def camera_pose(self) -> Matrix:
        """world_T_camera (optical frame): where the arm holds the camera now."""
        mount = self.camera.mount
        return self.arm.frame_pose(mount.frame) @ mount.frame_T_camera

    def true_camera_pose(self) -> Matrix:
        """world_T_camera as it really is, rendered from: the true mount (``sim.camera_mount``)
        on the arm as it really is, with a trial's base and mount errors."""
        frame = self.camera.mount.frame
        return self.arm.true_frame_pose(frame) @ self.true_camera_mount @ self._mount_error

    @property
    def robot(self) -> RobotModel:
        return self.arm.model

    def _physics(self, dt: float) -> None:
        """One control period of the arm, the world and the fingers."""
        true_dt = None
        if self._jitter > 0.0:
            scale = 1.0 + self._jitter * self._jitter_rng.standard_normal()
            true_dt = dt * float(np.clip(scale, 0.5, 1.5))
        self.arm.step(dt, true_dt)
        tcp = self.arm.true_tcp_pose()
        self.world.carry(tcp)
        released = self.gripper.step(dt, tcp)
        if released is not None:
            self.truth.released(released)

    def _sense(self, now: float) -> None:
        """The tactile watch at the control rate, read at the step's new instant."""
        tactile = self.tactile
        limit = tactile.limit if tactile is not None else None
        if limit is not None and self.gripper.squeezing() and tactile.pressure_at(now) > limit:
            self.gripper.stop()
        if self.on_step is not None:
            self.on_step(self)
        if tactile is not None:
            tactile.set_active(self.gripper.moving() or limit is not None, now)

    def _wait_tactile(self) -> None:
        """Back-pressure: the simulation never outruns its 1 kHz tactile stream, so
        every sample of simulated time reaches the driver."""
        if self.tactile is not None and self.tactile.active:
            self.tactile.pressure_at(self.clock.now())

    def recover(self) -> None:
        """A simulated arm never faults: nothing to recover."""

    def close(self) -> None:
        """Stop the device simulators and close their drivers (idempotent)."""
        if self.tactile is not None:
            self.tactile.close()
            self.tactile = None
