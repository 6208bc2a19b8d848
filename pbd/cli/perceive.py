"""``pbd perceive``: what the cell's camera detects, for checking a camera and its calibration.

Without ``--image`` or ``--camera`` it renders the simulated cell from the
robot's home pose, so the whole pixel path can be checked with no hardware.
World poses assume the robot stands at its home configuration.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import cv2
import numpy as np
import typer

from pbd import geometry
from pbd.bt.engine import load_cell
from pbd.cell.registry import cell_robot, open_cell, tag_table
from pbd.cli.common import EXIT_INVALID, EXIT_OK, fail_usage, print_invalid, warm_perception
from pbd.dsl.cell import CellFile
from pbd.dsl.validate import InvalidFiles
from pbd.perception.camera import CalibrationError, CameraModel, load_camera
from pbd.perception.perceive import Perceiver, PerceptionResult
from pbd.perception.sources import OpenCVCamera, SourceError


def home_camera_pose(cell: CellFile, cell_dir: Path) -> np.ndarray:
    """world_T_camera with the robot at its home configuration."""
    robot = cell_robot(cell, cell_dir)
    tool = cell.robot.base.matrix() @ robot.frame_pose(robot.home, robot.flange_frame)
    return tool @ cell.camera.mount.matrix()


def _text(result: PerceptionResult, camera_T_world: np.ndarray) -> str:
    lines = [f"{len(result.detections)} tag(s) detected, {len(result.observations)} object(s)"]
    for o in result.observations:
        p = o.pose[:3, 3]
        yaw = np.degrees(np.arctan2(o.pose[1, 0], o.pose[0, 0]))
        dist = np.linalg.norm((camera_T_world @ o.pose)[:3, 3])
        lines.append(
            f"  {o.instance_id:24s} world ({p[0]:+.4f}, {p[1]:+.4f}, {p[2]:+.4f}) m  "
            f"yaw {yaw:+7.2f} deg  {dist:.3f} m away  tags {list(o.tag_ids)}  "
            f"reprojection {o.reprojection_error_px:.3f} px"
        )
    for d in result.unknown:
        lines.append(f"  unknown tag {d.family}:{d.tag_id} (not in the cell's object types)")
    return "\n".join(lines)


def perceive(
    cell: Annotated[Path, typer.Option("--cell", help="cell file")],
    image: Annotated[Path | None, typer.Option("--image", help="an image file")] = None,
    camera: Annotated[int | None, typer.Option("--camera", help="OpenCV camera index")] = None,
    calibration: Annotated[
        Path | None, typer.Option("--calibration", help="OpenCV or ROS camera_info file")
    ] = None,
    save_image: Annotated[
        Path | None, typer.Option("--save-image", help="write the frame used here")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print one JSON object")] = False,
) -> None:
    """Detect tags and estimate object poses: from a file, a camera, or the simulated cell."""
    if image is not None and camera is not None:
        fail_usage("give --image or --camera, not both")
    for path in (cell, image, calibration):
        if path is not None and not path.is_file():
            fail_usage(f"{path}: no such file")
    try:
        cell_file, objects, _ = load_cell(cell)
    except InvalidFiles as exc:
        print_invalid(exc)
        raise typer.Exit(EXIT_INVALID) from None
    c = cell_file.camera
    mount = c.mount.matrix()
    try:
        model = (
            load_camera(calibration, mount)
            if calibration is not None
            else CameraModel(c.width, c.height, c.fx, c.fy, c.cx, c.cy, tuple(c.distortion), mount)
        )
    except CalibrationError as exc:
        fail_usage(str(exc))
    world_T_camera = home_camera_pose(cell_file, cell.parent)
    frame, source = _frame(cell_file, cell, objects, image, camera, world_T_camera)
    if frame.shape[:2] != (model.height, model.width):
        fail_usage(
            f"{source} is {frame.shape[1]}x{frame.shape[0]} but the camera model is "
            f"{model.width}x{model.height}"
        )
    if save_image is not None:
        cv2.imwrite(str(save_image), frame)
    warm_perception()
    result = Perceiver(model, tag_table(objects)).perceive(frame, world_T_camera)
    if as_json:
        typer.echo(json.dumps({"source": source, **result.to_dict()}, indent=2))
    else:
        typer.echo(f"{source}:")
        typer.echo(_text(result, geometry.invert(world_T_camera)))
    raise typer.Exit(EXIT_OK)


def _frame(cell_file, cell: Path, objects, image, camera, world_T_camera):
    """The grey frame to perceive, and a name for where it came from."""
    if image is not None:
        frame = cv2.imread(str(image), cv2.IMREAD_GRAYSCALE)
        if frame is None:
            fail_usage(f"{image}: not an image OpenCV can read")
        return frame, str(image)
    if camera is not None:
        try:
            source = OpenCVCamera(camera)
            frame, _ = source.read()
            source.close()
        except SourceError as exc:
            fail_usage(str(exc))
        return frame, f"camera {camera}"
    sim = open_cell(cell_file, objects, cell.parent)  # at home: the camera is where expected
    try:
        return sim.camera.capture().image, f"simulated camera of {cell_file.name}"
    finally:
        sim.close()


def register(app: typer.Typer) -> None:
    app.command()(perceive)
