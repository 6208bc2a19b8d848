"""The simulated cell's in-hand camera: the world rendered into pixels, then the
real detector and pose pipeline on those pixels.

Nothing here reads object poses for perception: observations come only from
what the tag detector finds in the rendered image, exactly the path a real
camera's frames take, so a green simulation exercises the real perception.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from pbd.cell.world import FLOOR_Z, SimWorld
from pbd.geometry import Matrix
from pbd.perception.camera import CameraModel
from pbd.perception.perceive import Perceiver, TagMount, TagTable, expected_visible
from pbd.perception.scene_memory import ObjectEstimate, ObjectObservation
from pbd.perception.sim_camera import SimCamera, SimObject, SimScene, SimTable, TagFace


def tag_table_of(world: SimWorld) -> TagTable:
    """Which tag belongs to which instance, and where it sits on it."""
    return TagTable(
        TagMount(t.tag_id, t.size, o.instance_id, o.object_type, t.object_T_tag, t.family)
        for o in world.objects.values()
        for t in o.tags
    )


class RenderedCamera:
    """Renders the sim world from the camera pose and perceives it."""

    def __init__(
        self,
        world: SimWorld,
        camera: CameraModel,
        *,
        noise_sigma: float = 0.0,
        blur_sigma_px: float = 0.0,
        seed: int = 0,
    ) -> None:
        self.world = world
        self.camera = camera
        self.renderer = SimCamera(
            camera,
            noise_sigma=noise_sigma,
            blur_sigma_px=blur_sigma_px,
            rng=np.random.default_rng(seed),
        )
        self.tag_table = tag_table_of(world)
        self.perceiver = Perceiver(camera, self.tag_table)
        t = world.table
        self._table = SimTable(0.0, (t.size_x, t.size_y), (t.center_x, t.center_y))
        self.last_image: np.ndarray | None = None

    def scene(self) -> SimScene:
        """What there is to see: the table and every object not on the floor."""
        objects = [
            SimObject(
                o.size,
                o.pose,
                [TagFace(t.tag_id, t.size, t.object_T_tag, t.family) for t in o.tags],
            )
            for o in self.world.objects.values()
            if o.pose[2, 3] > FLOOR_Z + 1e-6
        ]
        return SimScene(table=self._table, objects=objects)

    def capture(self, world_T_camera: Matrix) -> np.ndarray:
        """One grey image from ``world_T_camera``."""
        self.last_image = self.renderer.render(self.scene(), world_T_camera)
        return self.last_image

    def observe(
        self, world_T_camera: Matrix, now: float, priors: Mapping[str, Matrix] | None = None
    ) -> list[ObjectObservation]:
        """Render, detect and estimate: world-frame observations of what is in view."""
        image = self.capture(world_T_camera)
        return self.perceiver.perceive(image, world_T_camera, now, priors).observations

    def expected_in_view(
        self, world_T_camera: Matrix, estimates: list[ObjectEstimate]
    ) -> list[str]:
        """Instances whose last known pose puts a decodable tag in the image."""
        return expected_visible(self.camera, world_T_camera, self.tag_table, estimates)
