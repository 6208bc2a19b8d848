"""Scene helpers for the perception tests: tagged boxes and a camera looking down."""

from __future__ import annotations

import numpy as np

from pbd.geometry import axis_angle, invert, transform
from pbd.perception import SimObject, TagFace, TagMount

TAG = 0.04
BOX = (0.05, 0.05, 0.03)
TOP = transform(None, (0.0, 0.0, BOX[2]))  # object_T_tag of a tag on the box's top face


def look_down(x: float, y: float, height: float, tilt_axis=(1.0, 0.0, 0.0), tilt=0.0):
    """Camera pose ``height`` above (x, y), optical axis pointing down (optionally tilted)."""
    return transform(
        axis_angle(tilt_axis, tilt) @ axis_angle([1.0, 0.0, 0.0], np.pi), (x, y, height)
    )


def box(tag_id: int, x: float, y: float, yaw: float = 0.0) -> SimObject:
    return SimObject(
        BOX, transform(axis_angle([0, 0, 1], yaw), (x, y, 0.0)), [TagFace(tag_id, TAG, TOP)]
    )


def mount(tag_id: int, instance: str, object_type: str = "tray") -> TagMount:
    return TagMount(tag_id, TAG, instance, object_type, TOP)


def tag_grid(
    rng: np.random.Generator,
    side_px: float,
    fx: float,
    height: float = 0.6,
    half_extent=(0.25, 0.18),
    n_x: int = 4,
    n_y: int = 3,
) -> list[TagFace]:
    """Free tags on the table on an ``n_x`` x ``n_y`` grid, each ``side_px`` wide seen
    frontally from ``height`` by a camera of focal length ``fx``; random ids, spins and
    tilts up to 20°."""
    size = side_px * height / fx
    ids = rng.choice(587, n_x * n_y, replace=False)
    tags = []
    for k, tag_id in enumerate(ids):
        x = ((k % n_x) - (n_x - 1) / 2.0) / n_x * 2.0 * half_extent[0]
        y = ((k // n_x) - (n_y - 1) / 2.0) / n_y * 2.0 * half_extent[1]
        rot = axis_angle([0, 0, 1], rng.uniform(-np.pi, np.pi)) @ axis_angle(
            [*rng.normal(size=2), 0.0], rng.uniform(0.0, np.radians(20))
        )
        tags.append(TagFace(int(tag_id), size, transform(rot, (x, y, 0.0))))
    return tags


def board_views(board, camera, n: int, seed: int = 1, spread: float = 1.0):
    """Camera poses that see ``board`` (:class:`~pbd.perception.board.AprilGrid`, in the
    world at the identity) from 0.22-0.4 m, tilted up to 40°, the board wandering over the
    image (``spread`` scales how far off-centre it is aimed)."""
    rng = np.random.default_rng(seed)
    w, h = board.extent_m
    centre = np.array([w / 2.0, h / 2.0, 0.0])
    poses = []
    for _ in range(n):
        tilt = axis_angle([*rng.normal(size=2), 0.0], rng.uniform(0.1, 0.7))
        look = (
            tilt @ axis_angle([1, 0, 0], np.pi) @ axis_angle([0, 0, 1], rng.uniform(-np.pi, np.pi))
        )
        eye = centre + tilt @ np.array([0.0, 0.0, rng.uniform(0.22, 0.4)])
        aim = axis_angle([*rng.normal(size=2), 0.0], spread * rng.uniform(0.0, 0.35))
        poses.append(transform(look, eye) @ transform(aim))
    return poses


def print_views(extent_m, n: int, seed: int = 1, spread: float = 1.0):
    """``camera_T_board`` of views of a printed board in OpenCV's frame (x along its rows,
    y down the page, z into it; ``extent_m`` its width and height from the origin) from
    0.22-0.4 m, tilted up to 40°, rolled at random, the board wandering over the image."""
    rng = np.random.default_rng(seed)
    centre = np.array([extent_m[0] / 2.0, extent_m[1] / 2.0, 0.0])
    poses = []
    for _ in range(n):
        tilt = axis_angle([*rng.normal(size=2), 0.0], rng.uniform(0.1, 0.7))
        look = tilt @ axis_angle([0, 0, 1], rng.uniform(-np.pi, np.pi))
        eye = centre - tilt @ np.array([0.0, 0.0, rng.uniform(0.22, 0.4)])
        aim = axis_angle([*rng.normal(size=2), 0.0], spread * rng.uniform(0.0, 0.35))
        poses.append(invert(transform(look, eye) @ transform(aim)))
    return poses
