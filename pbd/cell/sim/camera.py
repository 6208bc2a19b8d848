"""The simulated cell's in-hand camera: the world rendered into pixels.

Frames leave this camera as images only; what is in them is found by the
real detector and pose pipeline (:mod:`pbd.cell.perception`), exactly the
path a real camera's frames take, so a green simulation exercises the real
perception.

The camera may render from elsewhere than it reports: a real camera's stated
mount (the cell file's) is only as good as its calibration, so the sim can hold
the camera at a true mount of its own (``sim.camera_mount``) while frames carry
the pose the stated mount gives, as a real cell's would.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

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
        render_pose: Callable[[], Matrix] | None = None,
        props: Sequence[SimObject] = (),
        noise_sigma: float = 0.0,
        blur_sigma_px: float = 0.0,
        seed: int = 0,
        exposure: float = 1.0,
        depth: bool = False,
    ) -> None:
        """``pose``: where the cell believes the camera is (reported with each frame);
        ``render_pose``: where it really is (rendered from; default the same); ``props``:
        things only the camera sees (a calibration board); ``depth``: each frame also
        carries the depth rendered from the same faces."""
        self.depth = depth
        self.world = world
        self.model = model
        self.mount = mount
        self._pose = pose
        self._render_pose = render_pose if render_pose is not None else pose
        self._props = list(props)  # seen, not simulated: calibration boards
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
        """What there is to see: the table, the props and every object not on the floor."""
        objects = [
            SimObject(
                o.size,
                o.pose,
                [TagFace(t.tag_id, t.size, t.object_T_tag, t.family) for t in o.tags],
            )
            for o in self.world.objects.values()
            if o.pose[2, 3] > FLOOR_Z + 1e-6
        ]
        return SimScene(table=self._table, objects=self._props + objects)

    def capture(self) -> Frame:
        """One grey image from where the camera really is, stamped with where it says it is."""
        scene, at = self.scene(), self._render_pose()
        self.last_image = self.renderer.render(scene, at)
        depth = self.renderer.render_depth(scene, at) if self.depth else None
        return Frame(self.last_image, self._clock(), self._pose(), depth)
