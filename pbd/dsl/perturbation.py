"""Perturbation specs: the variation a cell will see, as distributions to draw trials from.

``pbd certify`` runs a task many times on the simulated cell, each trial a seed
that draws one value from each distribution here: where the objects lie and
whether they are there, how the camera sees and where it really sits, how the
gripper squeezes, how noisy the finger pads are, where the robot's base really
stands and how regular its control period is. A spec is a JSON file of kind
``perturbation`` (schema ``schemas/perturbation.schema.json``) or one of the named
presets (:data:`PRESETS`). Every distribution is zero-mean and symmetric about the
cell file's own value; ``scale`` 0 turns a knob off.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from pbd.dsl.files import DocumentBase
from pbd.dsl.geometry_types import Strict
from pbd.dsl.objects import NAME_PATTERN


class Spread(Strict):
    """A zero-mean draw: ``normal`` (std ``scale``, cut at 3 std) or ``uniform`` (±scale)."""

    distribution: Literal["normal", "uniform"] = Field(
        "normal", description="normal: std = scale, truncated at 3 std; uniform: within ±scale"
    )
    scale: float = Field(0.0, ge=0.0, description="std (normal) or half-width (uniform)")


def _off() -> Spread:
    return Spread()


class ObjectVariation(Strict):
    """Where the scene's objects really lie, and whether they are there at all."""

    position_m: Spread = Field(
        default_factory=_off, description="offset along world x and along world y (each), m"
    )
    yaw_rad: Spread = Field(default_factory=_off, description="turn about world z, rad")
    tilt_rad: Spread = Field(
        default_factory=_off, description="tilt about a horizontal axis of random direction, rad"
    )
    missing_probability: float = Field(
        0.0, ge=0.0, le=1.0, description="chance that an instance is not on the table at all"
    )
    types: list[str] | None = Field(
        None,
        description="object types these apply to (default: every instance of the scene)",
    )


class CameraVariation(Strict):
    """How the camera sees, and where it really sits against its calibration."""

    noise: Spread = Field(
        default_factory=_off, description="extra pixel noise (std, grey levels; |draw| is added)"
    )
    blur_px: Spread = Field(
        default_factory=_off, description="extra Gaussian blur, px (|draw| is added)"
    )
    exposure: Spread = Field(
        default_factory=_off, description="relative exposure change (gain 1 + draw)"
    )
    mount_position_m: Spread = Field(
        default_factory=_off, description="mount calibration error along each axis, m"
    )
    mount_rotation_rad: Spread = Field(
        default_factory=_off, description="mount calibration error about each axis, rad"
    )


class GripperVariation(Strict):
    """What the fingers really do per unit commanded."""

    force_scale: Spread = Field(
        default_factory=_off, description="relative force error (1 + draw per newton)"
    )
    speed_scale: Spread = Field(
        default_factory=_off, description="relative speed error (1 + draw per m/s)"
    )


class TactileVariation(Strict):
    """The finger-pad sensor's noise."""

    noise_pa: Spread = Field(
        default_factory=_off, description="extra rms taxel noise, Pa (|draw| is added)"
    )


class BaseVariation(Strict):
    """Where the robot's base really stands against the cell file's calibration."""

    position_m: Spread = Field(default_factory=_off, description="error along each axis, m")
    rotation_rad: Spread = Field(default_factory=_off, description="error about each axis, rad")


class ControlVariation(Strict):
    """How regular the arm's control period is."""

    period_jitter: float = Field(
        0.0, ge=0.0, le=0.2, description="relative rms of each control period's true length"
    )


class PerturbationFile(DocumentBase):
    """The variation a task is certified against (each trial draws once from each)."""

    kind: Literal["perturbation"] = "perturbation"
    name: str = Field(pattern=NAME_PATTERN, description="name shown in reports")
    objects: ObjectVariation = Field(default_factory=ObjectVariation)
    camera: CameraVariation = Field(default_factory=CameraVariation)
    gripper: GripperVariation = Field(default_factory=GripperVariation)
    tactile: TactileVariation = Field(default_factory=TactileVariation)
    base: BaseVariation = Field(default_factory=BaseVariation)
    control: ControlVariation = Field(default_factory=ControlVariation)


def _spread(scale: float) -> dict:
    return {"distribution": "normal", "scale": scale}


_PRESET_BODIES: dict[str, dict] = {
    "nominal": {"description": "no variation: only the sim's own noise, drawn per seed"},
    "shop-floor": {
        "description": "a tidy production cell: parts within a few mm, calibrated camera",
        "objects": {"position_m": _spread(0.004), "yaw_rad": _spread(0.05)},
        "camera": {
            "noise": _spread(1.0),
            "blur_px": _spread(0.4),
            "exposure": _spread(0.1),
            "mount_position_m": _spread(0.0005),
            "mount_rotation_rad": _spread(0.002),
        },
        "gripper": {"force_scale": _spread(0.05), "speed_scale": _spread(0.05)},
        "tactile": {"noise_pa": _spread(20.0)},
        "base": {"position_m": _spread(0.0005), "rotation_rad": _spread(0.001)},
        "control": {"period_jitter": 0.02},
    },
    "harsh": {
        "description": "a cluttered cell: parts far off, poor light, a loose camera mount",
        "objects": {
            "position_m": _spread(0.012),
            "yaw_rad": _spread(0.15),
            "tilt_rad": _spread(0.005),
            "missing_probability": 0.02,
        },
        "camera": {
            "noise": _spread(3.0),
            "blur_px": _spread(1.0),
            "exposure": _spread(0.25),
            "mount_position_m": _spread(0.002),
            "mount_rotation_rad": _spread(0.008),
        },
        "gripper": {"force_scale": _spread(0.15), "speed_scale": _spread(0.15)},
        "tactile": {"noise_pa": _spread(80.0)},
        "base": {"position_m": _spread(0.002), "rotation_rad": _spread(0.004)},
        "control": {"period_jitter": 0.08},
    },
}

PRESETS: dict[str, PerturbationFile] = {
    name: PerturbationFile.model_validate(
        {"schema_version": 1, "kind": "perturbation", "name": name, **body}
    )
    for name, body in _PRESET_BODIES.items()
}
"""The named presets: ``nominal`` (none), ``shop-floor`` (a tidy cell), ``harsh``."""
