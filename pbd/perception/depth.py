"""Depth images into coloured point clouds in the world frame.

A camera that delivers depth aligned to its image (the simulated camera renders it
with the same faces as the image, :meth:`~pbd.perception.sim_camera.SimCamera.render_depth`)
gives, per pixel, the distance along the optical axis; :func:`point_cloud` turns it into
the world points it saw, each with its grey level, decimated by ``stride`` (a 640x480
frame is 307 200 points; a viewer or a network stream wants a few ten thousand).
:func:`frame_cloud` is the one every consumer of a cell's frames calls (the viewer,
the recorder, the ROS 2 bridge): a frame's cloud is computed once, however many show it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from pbd.geometry import Matrix
from pbd.perception.camera import CameraModel


@dataclass(frozen=True)
class PointCloud:
    """World points (N, 3) and the grey level each was seen with (N,) uint8."""

    points: np.ndarray
    grey: np.ndarray

    def __len__(self) -> int:
        return len(self.points)


def point_cloud(
    depth: np.ndarray,
    camera: CameraModel,
    world_T_camera: Matrix,
    image: np.ndarray | None = None,
    *,
    stride: int = 1,
) -> PointCloud:
    """The points of every ``stride``-th pixel (both ways) with a finite depth; the
    camera's distortion is taken out of each pixel's ray."""
    if stride < 1:
        raise ValueError(f"stride must be at least 1, got {stride}")
    d = np.asarray(depth, dtype=np.float64)
    if d.shape != (camera.height, camera.width):
        raise ValueError(f"depth is {d.shape[1]}x{d.shape[0]}, the camera {camera.width}x"
                         f"{camera.height}")  # fmt: skip
    v, u = np.mgrid[0 : camera.height : stride, 0 : camera.width : stride]
    z = d[v, u]
    keep = np.isfinite(z) & (z > 0.0)
    u, v, z = u[keep].astype(float), v[keep].astype(float), z[keep]
    ideal = camera.undistort_pixels(np.column_stack((u, v)))
    rays = np.column_stack(
        ((ideal[:, 0] - camera.cx) / camera.fx, (ideal[:, 1] - camera.cy) / camera.fy)
    )
    cam = np.column_stack((rays * z[:, None], z))
    world_T_camera = np.asarray(world_T_camera, dtype=float)
    points = cam @ world_T_camera[:3, :3].T + world_T_camera[:3, 3]
    grey = (
        np.asarray(image)[v.astype(int), u.astype(int)].astype(np.uint8)
        if image is not None
        else np.full(len(points), 255, np.uint8)
    )
    return PointCloud(points, grey)


STRIDE = 4
"""The stride of the clouds shown, recorded and published (19 200 points at 640x480)."""
_LAST: list[Any] = [None, None]  # the frame, its cloud


def frame_cloud(frame: Any, camera: CameraModel) -> PointCloud | None:
    """The cloud of a cell's ``Frame`` at ``STRIDE`` (None without depth), computed once
    per frame: the latest one is kept for the next caller."""
    if frame is None or getattr(frame, "depth", None) is None:
        return None
    if _LAST[0] is not frame:
        cloud = point_cloud(frame.depth, camera, frame.world_T_camera, frame.image, stride=STRIDE)
        _LAST[:] = [frame, cloud]
    return _LAST[1]
