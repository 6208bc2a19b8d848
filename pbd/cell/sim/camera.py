"""The simulated cell's in-hand camera: the world rendered into pixels.

Frames leave this camera as images only; what is in them is found by the
real detector and pose pipeline (:mod:`pbd.cell.perception`), exactly the
path a real camera's frames take, so a green simulation exercises the real
perception.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from pbd.cell.interfaces import CameraMount, Frame
from pbd.cell.sim.world import FLOOR_Z, SimWorld
from pbd.geometry import Matrix
from pbd.perception.camera import CameraModel
from pbd.perception.image_model import ImageModel
from pbd.perception.sim_camera import SimCamera, SimObject, SimScene, SimTable, TagFace


class RenderedCamera:
    """Renders the sim world from where the arm holds the camera."""

    def __init__(
        self,
        world: SimWorld,
        model: CameraModel,
        mount: CameraMount,
        pose: Callable[[], Matrix],
        clock: Callable[[], float],
        *,
        noise_sigma: float = 0.0,
        blur_sigma_px: float = 0.0,
        seed: int = 0,
        true_pose: Callable[[], Matrix] | None = None,
        exposure: float = 1.0,
    ) -> None:
        """``pose``: where the cell believes the camera is (reported with each frame);
        ``true_pose``: where it really is (rendered from; default the same)."""
        self.world = world
        self.model = model
        self.mount = mount
        self._pose = pose
        self._true_pose = true_pose or pose
        self._clock = clock
        self.renderer = SimCamera(
            model,
            noise_sigma=noise_sigma,
            blur_sigma_px=blur_sigma_px,
            rng=np.random.default_rng(seed),
            image_model=ImageModel(exposure=exposure) if exposure != 1.0 else None,
        )
        t = world.table
        self._table = SimTable(0.0, (t.size_x, t.size_y), (t.center_x, t.center_y))
        self.last_image: np.ndarray | None = None

    def pose(self) -> Matrix:
        return self._pose()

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

    def capture(self) -> Frame:
        """One grey image from where the camera is now."""
        self.last_image = self.renderer.render(self.scene(), self._true_pose())
        return Frame(self.last_image, self._clock(), self._pose())
