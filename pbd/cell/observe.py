"""Simulated detections from ground truth, for cells without a rendered camera.

A tag counts as seen when it faces the camera, lies in front of it within
range, projects inside the image, and nothing rests on its object's top.
The pose reported is the true pose perturbed by Gaussian noise, and the
observation goes to the same :class:`SceneMemory` that real detections feed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pbd import geometry
from pbd.cell.world import SimWorld
from pbd.geometry import Matrix
from pbd.perception.scene_memory import ObjectObservation


@dataclass(frozen=True)
class PinholeView:
    """What the camera can see: image size, intrinsics and range."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    max_range: float = 1.5

    def sees(self, camera_T_point: np.ndarray, margin_px: float = 10.0) -> bool:
        x, y, z = camera_T_point
        if z <= 0.05 or z > self.max_range:
            return False
        u = self.fx * x / z + self.cx
        v = self.fy * y / z + self.cy
        return (
            margin_px <= u <= self.width - margin_px and margin_px <= v <= self.height - margin_px
        )


def _noisy(pose: Matrix, rng: np.random.Generator, sigma_m: float, sigma_rad: float) -> Matrix:
    noisy = pose.copy()
    noisy[:3, 3] += rng.normal(0.0, sigma_m, 3)
    if sigma_rad > 0:
        axis = rng.normal(size=3)
        noisy[:3, :3] = geometry.axis_angle(axis, rng.normal(0.0, sigma_rad)) @ pose[:3, :3]
    return noisy


class GroundTruthObserver:
    """Turns what the simulated camera would see into world-frame observations."""

    def __init__(
        self, world: SimWorld, view: PinholeView, *, noise_m: float, noise_rad: float, seed: int
    ) -> None:
        self.world = world
        self.view = view
        self.noise_m = noise_m
        self.noise_rad = noise_rad
        self.rng = np.random.default_rng(seed)

    def observe(self, world_T_camera: Matrix, now: float) -> list[ObjectObservation]:
        camera_T_world = geometry.invert(world_T_camera)
        seen = []
        for obj in self.world.objects.values():
            if obj.held or obj.fell:
                continue
            visible = []
            for tag in obj.tags:
                world_T_tag = obj.pose @ tag.object_T_tag
                in_cam = camera_T_world @ world_T_tag
                to_camera = -in_cam[:3, 3] / np.linalg.norm(in_cam[:3, 3])
                facing = float(in_cam[:3, 2] @ to_camera) > 0.3
                top_face = tag.object_T_tag[2, 3] >= obj.size[2] - 1e-6
                hidden = top_face and self.world.covered(obj)
                if facing and not hidden and self.view.sees(in_cam[:3, 3]):
                    visible.append(tag.tag_id)
            if visible:
                pose = _noisy(obj.pose, self.rng, self.noise_m, self.noise_rad)
                seen.append(
                    ObjectObservation(obj.instance_id, obj.object_type, pose, now, tuple(visible))
                )
        return seen
