"""One trial's draw: a seed and a spec give the cell as it really is for that trial.

The draw is a pure function of (spec, cell file, seed): every knob draws from its
own random stream (``default_rng([seed, knob])``), so the same seed gives the same
trial on any machine and in any worker, and switching one knob on or off leaves
the others' draws as they were. The seed also becomes the simulation's own seed
(camera noise, tactile noise), so a trial is reproduced exactly by its seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pbd import geometry
from pbd.cell.perturbation import CellPerturbation
from pbd.dsl.cell import CellFile, InstanceSpec
from pbd.dsl.geometry_types import Pose
from pbd.dsl.perturbation import PerturbationFile, Spread

TRIAL_START_S = 2.0
"""Simulated time every trial starts at (well after the cell's set-up, which takes
0.05-0.5 s of it depending on the machine's load): trials repeat bit for bit."""
TRUNCATE_STD = 3.0
"""Normal draws are cut at this many standard deviations (no absurd outliers)."""

# Stream numbers of the knobs (fixed: changing one would change every recorded trial).
_OBJECTS, _CAMERA, _MOUNT, _GRIPPER, _TACTILE, _BASE = range(1, 7)


@dataclass(frozen=True)
class TrialDraw:
    """What one seed drew: the cell file as the scene really is, the truth's departures
    from the calibration, and how far from nominal the trial is."""

    seed: int
    cell: CellFile
    perturbation: CellPerturbation
    magnitude: float
    """Root mean square of the standardised draws of every active knob (0: nominal)."""
    draws: dict[str, float] = field(default_factory=dict)
    """A few drawn values by name (SI units), for the report."""


class _Stream:
    """Draws from one knob's stream, remembering each standardised value."""

    def __init__(self, seed: int, knob: int, standardised: list[float]) -> None:
        self.rng = np.random.default_rng([seed, knob])
        self.z = standardised

    def spread(self, s: Spread) -> float:
        """One zero-mean draw (always consumed, so a knob's stream does not depend on
        whether other values are active)."""
        if s.distribution == "normal":
            unit = float(np.clip(self.rng.standard_normal(), -TRUNCATE_STD, TRUNCATE_STD))
        else:
            unit = float(self.rng.uniform(-1.0, 1.0)) * math.sqrt(3.0)  # std 1
        if s.scale > 0.0:
            self.z.append(unit)
        return unit * s.scale / (1.0 if s.distribution == "normal" else math.sqrt(3.0))

    def vector(self, s: Spread) -> np.ndarray:
        return np.array([self.spread(s) for _ in range(3)])


def _rigid_error(stream: _Stream, position: Spread, rotation: Spread) -> np.ndarray:
    """A small rigid transform: translation and a rotation vector, each axis drawn."""
    offset = stream.vector(position)
    rotvec = stream.vector(rotation)
    angle = float(np.linalg.norm(rotvec))
    rot = geometry.axis_angle(rotvec, angle) if angle > 0.0 else np.eye(3)
    return geometry.transform(rot, offset)


def _moved_instances(
    spec: PerturbationFile, cell: CellFile, stream: _Stream
) -> tuple[list[InstanceSpec], float, int]:
    """The scene's instances where they really lie; (instances, worst offset m, missing)."""
    v = spec.objects
    kept, worst, missing = [], 0.0, 0
    for inst in cell.scene.instances:
        dx, dy = stream.spread(v.position_m), stream.spread(v.position_m)
        yaw, tilt = stream.spread(v.yaw_rad), stream.spread(v.tilt_rad)
        tilt_dir = float(stream.rng.uniform(0.0, 2.0 * math.pi))
        absent = float(stream.rng.random()) < v.missing_probability
        if (v.types is not None and inst.type not in v.types) or (
            not absent and dx == dy == yaw == tilt == 0.0
        ):
            kept.append(inst)  # untouched: the file's pose exactly
            continue
        if absent:
            missing += 1
            continue
        pose = inst.pose.matrix()
        rot = geometry.axis_angle((math.cos(tilt_dir), math.sin(tilt_dir), 0.0), tilt)
        rot = rot @ geometry.axis_angle((0.0, 0.0, 1.0), yaw) @ pose[:3, :3]
        moved = geometry.transform(rot, pose[:3, 3] + np.array([dx, dy, 0.0]))
        worst = max(worst, math.hypot(dx, dy))
        kept.append(inst.model_copy(update={"pose": Pose.from_matrix("world", moved)}))
    return kept, worst, missing


def draw_trial(spec: PerturbationFile, cell: CellFile, seed: int) -> TrialDraw:
    """The trial ``seed`` draws from ``spec`` on ``cell`` (a pure function)."""
    z: list[float] = []
    objects = _Stream(seed, _OBJECTS, z)
    instances, worst_offset, missing = _moved_instances(spec, cell, objects)

    camera, c = _Stream(seed, _CAMERA, z), spec.camera
    extra_noise, extra_blur = abs(camera.spread(c.noise)), abs(camera.spread(c.blur_px))
    exposure = max(0.05, 1.0 + camera.spread(c.exposure))
    mount = _rigid_error(_Stream(seed, _MOUNT, z), c.mount_position_m, c.mount_rotation_rad)

    gripper, g = _Stream(seed, _GRIPPER, z), spec.gripper
    force_scale = max(0.05, 1.0 + gripper.spread(g.force_scale))
    speed_scale = max(0.05, 1.0 + gripper.spread(g.speed_scale))
    tactile_noise = abs(_Stream(seed, _TACTILE, z).spread(spec.tactile.noise_pa))
    base = _rigid_error(_Stream(seed, _BASE, z), spec.base.position_m, spec.base.rotation_rad)

    sim = cell.sim.model_copy(
        update={
            "seed": seed,
            "image_noise": cell.sim.image_noise + extra_noise,
            "image_blur_px": cell.sim.image_blur_px + extra_blur,
        }
    )
    scene = cell.scene.model_copy(update={"instances": instances})
    real = cell.model_copy(update={"scene": scene, "sim": sim})
    perturbation = CellPerturbation(
        base_error=base,
        camera_mount_error=mount,
        exposure=exposure,
        gripper_force_scale=force_scale,
        gripper_speed_scale=speed_scale,
        tactile_extra_noise_pa=tactile_noise,
        control_period_jitter=spec.control.period_jitter,
        start_at_s=TRIAL_START_S,
    )
    draws = {
        "object_offset_m": worst_offset,
        "objects_missing": float(missing),
        "camera_mount_error_m": float(np.linalg.norm(mount[:3, 3])),
        "base_error_m": float(np.linalg.norm(base[:3, 3])),
        "exposure": exposure,
        "gripper_force_scale": force_scale,
    }
    magnitude = math.sqrt(sum(v * v for v in z) / len(z)) if z else 0.0
    return TrialDraw(seed, real, perturbation, magnitude, draws)
