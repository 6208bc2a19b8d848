"""Depth from the simulated camera: the same faces as its image, and the point cloud it
gives lies on the table and on the objects (the issue's bar: within 2 mm)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pbd.bt.engine import load_cell
from pbd.cell.registry import open_cell
from pbd.geometry import axis_angle, transform
from pbd.perception import CameraModel, SimCamera, SimObject, SimScene, SimTable
from pbd.perception.depth import point_cloud

from .scenes import look_down


def box_distance(points: np.ndarray, obj: SimObject) -> np.ndarray:
    """Distance of each point to the surface of the box (0 on it, either side)."""
    local = (points - obj.world_T_object[:3, 3]) @ obj.world_T_object[:3, :3]
    half = np.array([obj.size_xyz[0] / 2, obj.size_xyz[1] / 2, obj.size_xyz[2] / 2])
    q = np.abs(local - np.array([0.0, 0.0, half[2]])) - half
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    inside = np.minimum(np.max(q, axis=1), 0.0)
    return np.abs(outside + inside)


@pytest.mark.parametrize("distortion", [(), (-0.2, 0.05, 0.001, -0.0005, 0.0)])
def test_the_point_cloud_lies_on_the_table_and_the_boxes(distortion) -> None:
    camera = CameraModel(640, 480, 600.0, 600.0, 319.5, 239.5, distortion)
    turned = transform(axis_angle([0, 0, 1], 0.64), (0.12, 0.05, 0.0))
    boxes = [SimObject((0.1, 0.06, 0.03), np.eye(4)), SimObject((0.05, 0.05, 0.09), turned)]
    scene = SimScene(table=SimTable(size_xy=(2.0, 2.0)), objects=boxes)
    pose = look_down(0.02, 0.0, 0.45, tilt=0.3)
    sim = SimCamera(camera)
    depth = sim.render_depth(scene, pose)
    assert depth.shape == (480, 480 * 4 // 3) and depth.dtype == np.float32
    cloud = point_cloud(depth, camera, pose, sim.render(scene, pose), stride=2)
    assert len(cloud) > 0.9 * (240 * 320)  # the table fills the view
    on_table = np.abs(cloud.points[:, 2])
    nearest = np.minimum(on_table, np.min([box_distance(cloud.points, b) for b in boxes], axis=0))
    assert nearest.max() < 1e-6  # exact at each pixel centre (float32 depth): the bar is 2 mm
    for b in boxes:
        top = b.world_T_object[2, 3] + b.size_xyz[2]
        footprint = np.linalg.norm(cloud.points[:, :2] - b.world_T_object[:2, 3], axis=1) < 0.01
        assert np.sum(footprint & (np.abs(cloud.points[:, 2] - top) < 0.002)) > 20


def test_depth_is_nan_where_nothing_is_and_matches_a_ray_by_hand() -> None:
    camera = CameraModel.ideal(160, 120, np.radians(60.0))
    scene = SimScene(table=SimTable(size_xy=(0.2, 0.2)))
    pose = look_down(0.0, 0.0, 0.5)
    depth = SimCamera(camera).render_depth(scene, pose)
    assert np.isnan(depth[0, 0])  # beyond the 0.2 m table
    assert depth[60, 80] == pytest.approx(0.5, abs=1e-5)  # straight down onto it


def test_a_cell_whose_camera_delivers_depth_gives_it_with_each_frame(tmp_path) -> None:
    from examples_copy import REPO

    cell_path = tmp_path / "cell.json"
    doc = json.loads((REPO / "examples" / "cells" / "sim_panda.json").read_text())
    doc["camera"]["depth"] = True
    doc["objects"] = [{"include": str(REPO / "examples" / "objects" / "trays.json")}]
    doc.pop("$schema")
    cell_path.write_text(json.dumps(doc))
    cell_file, objects, _ = load_cell(cell_path)
    cell = open_cell(cell_file, objects, tmp_path)
    try:
        frame = cell.camera.capture()
    finally:
        cell.close()
    assert frame.depth is not None and frame.depth.shape == frame.image.shape
    cloud = point_cloud(frame.depth, cell.camera.model, frame.world_T_camera, stride=8)
    assert np.median(np.abs(cloud.points[:, 2])) < 0.002  # mostly the table, at z = 0
