"""How a simulated cell's truth departs from its calibration, for one certification trial.

A cell file states what the cell believes: where the robot's base stands, where
the camera sits on the flange, what the gripper's force and speed are. On the
floor the truth differs a little. A :class:`CellPerturbation` carries those
differences, already drawn, to a backend that can simulate them (``sim``); what
the scene holds (object poses, which objects are there, image noise) is the cell
file's own business and is perturbed there. Every field's default is the identity,
so ``CellPerturbation()`` changes nothing.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pbd.geometry import Matrix


def _identity() -> Matrix:
    return np.eye(4)


@dataclass(frozen=True)
class CellPerturbation:
    """One trial's departures of the truth from the cell file (identity by default)."""

    base_error: Matrix = field(default_factory=_identity)
    """true world_T_base = the cell file's world_T_base @ base_error."""
    camera_mount_error: Matrix = field(default_factory=_identity)
    """true frame_T_camera = the calibrated frame_T_camera @ camera_mount_error."""
    exposure: float = 1.0
    """Gain on the image's radiance (0.7: under-exposed; > 1 clips the whites)."""
    gripper_force_scale: float = 1.0
    """Squeezing force the fingers really apply per newton commanded."""
    gripper_speed_scale: float = 1.0
    """Finger speed really reached per m/s commanded."""
    tactile_extra_noise_pa: float = 0.0
    """Rms taxel noise added to the sensor's own, Pa."""
    start_at_s: float = 0.0
    """Simulated time the run starts at once the cell is set up (0: as soon as it is).
    Setting up (the tactile tare) takes a wall-clock-dependent stretch of simulated
    time; a fixed start later than that makes every trial of a seed repeat exactly."""
    control_period_jitter: float = 0.0
    """Relative rms of each control period's true length (the arm integrates the
    commanded joint velocities over the true length; the controller assumes the nominal)."""
