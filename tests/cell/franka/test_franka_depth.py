"""Depth on the Franka backend: franky-sim's hand camera renders MuJoCo's depth with its
image, the cell (``camera.depth``) delivers it with each frame, and the point cloud it
gives lies on MuJoCo's table and trays (the issue's bar: within 2 mm)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from franky_rig import FrankySim, scene_command
from mujoco_camera import MujocoHandCamera
from test_franka_wafer_trays import EXAMPLES, bottom, franka_copy, mujoco_poses

from pbd.bt.engine import load_cell
from pbd.cell.registry import open_cell
from pbd.perception.depth import point_cloud

NEAR_M = 0.2
"""Nearer than this the hand camera sees the Hand's own fingers, which no truth here has."""


def on_a_box(points: np.ndarray, world_T_bottom: np.ndarray, size) -> np.ndarray:
    """Distance of each point to the surface of the box standing on ``world_T_bottom``."""
    local = (points - world_T_bottom[:3, 3]) @ world_T_bottom[:3, :3]
    half = np.array(size) / 2
    q = np.abs(local - np.array([0.0, 0.0, half[2]])) - half
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    return np.abs(outside + np.minimum(np.max(q, axis=1), 0.0))


def test_the_hand_cameras_depth_lies_on_mujocos_table_and_trays(tmp_path: Path) -> None:
    sim_cell, objects, _ = load_cell(EXAMPLES / "cells" / "sim_panda.json")
    with FrankySim(scene_command(sim_cell, objects), ready_port=1400) as sim:
        _, cell_path = franka_copy(tmp_path, sim.host)
        data = json.loads(cell_path.read_text(encoding="utf-8"))
        data["camera"]["depth"] = True
        cell_path.write_text(json.dumps(data), encoding="utf-8")
        cell_file, types, _ = load_cell(cell_path)
        cell = open_cell(cell_file, types, tmp_path)
        try:
            cell.camera.source = MujocoHandCamera(sim.host)
            frame = cell.camera.capture()
            truth = mujoco_poses(sim.host)
        finally:
            cell.close()
    assert frame.depth is not None and frame.depth.shape == frame.image.shape
    cloud = point_cloud(frame.depth, cell.camera.model, frame.world_T_camera, stride=4)
    far = np.linalg.norm(cloud.points - frame.world_T_camera[:3, 3], axis=1) > NEAR_M
    points = cloud.points[far]
    assert len(points) > 5000
    trays = {i.type + "#" + str(i.tag_id) for i in sim_cell.scene.instances}
    nearest = np.abs(points[:, 2])  # MuJoCo's ground plane is the table top, z = 0
    for instance in trays:
        d = objects[instance.split("#")[0]].dimensions
        box = on_a_box(points, bottom(truth, objects, instance), (d.x, d.y, d.z))
        nearest = np.minimum(nearest, box)
    assert np.percentile(nearest, 99) < 0.002, np.percentile(nearest, [50, 99, 100])
    assert np.sum(nearest > 0.002) < 0.01 * len(points)  # edges where a pixel spans two faces
