"""Compile the perception kernels before the first frame needs them.

The edge refit and the fusion are numba kernels cached beside their modules: the
first use after installing compiles them (5-10 s), every later process loads them
(~0.3 s). ``make`` runs ``python -m pbd.perception.warmup`` once after installing, and
the commands that perceive call :func:`warm_up` before they start, so that cost never
lands, unannounced, in the middle of a run.
"""

from __future__ import annotations

import time

import numpy as np

from pbd.geometry import axis_angle, transform
from pbd.perception.camera import CameraModel
from pbd.perception.pose import refine_object_poses, square_points
from pbd.perception.refine import refine_corners


def warm_up() -> float:
    """Run both kernels once on a synthetic tag, with the types a frame gives them;
    returns the seconds it took (long only when they had to be compiled)."""
    start = time.perf_counter()
    image = np.full((64, 64), 230, np.uint8)
    image[16:48, 16:48] = 25
    quad = np.array([[15.5, 15.5], [47.5, 15.5], [47.5, 47.5], [15.5, 47.5]])
    refine_corners(image, [quad], [8])
    camera = CameraModel.ideal(64, 64, 1.0)
    cam_T_tag = transform(axis_angle([1.0, 0.0, 0.0], np.pi), (0.0, 0.0, 0.5))
    corners = square_points(0.04) @ cam_T_tag[:3, :3].T + cam_T_tag[:3, 3]
    refine_object_poses(
        [cam_T_tag],
        [square_points(0.04)],
        [camera.project(corners)],
        camera,
        up_cam=cam_T_tag[:3, 2],
    )
    return time.perf_counter() - start


if __name__ == "__main__":
    print(f"perception kernels ready ({warm_up():.1f} s)")
