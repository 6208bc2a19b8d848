"""``pbd perceive``: what the cell's camera detects, and from where.

Without ``--frame`` or ``--camera`` it looks through the cell's own camera: the
simulated cell renders its pixels, from the robot's home pose, or from the
viewpoint ``--from`` / ``--configuration`` names (the robot moves there first),
so a task's survey pose can be tried before the task is written. ``--image``
writes the frame with the detections drawn. Poses of ``--frame`` and ``--camera``
images assume the robot stands at its home configuration.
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
from pbd.bt.motion_guard import MotionGuard, TransferRefused
from pbd.cell.cell_file import cell_configurations, cell_robot, tag_table
from pbd.cell.errors import CellError
from pbd.cell.interfaces import TABLE_Z, Cell, Goal, GoalRejected, JointGoal
from pbd.cell.perception import describe_viewpoint
from pbd.cell.registry import open_cell
from pbd.cli.common import EXIT_INVALID, EXIT_OK, fail_usage, print_invalid, warm_kernels
from pbd.cli.output import check_output, write_output
from pbd.dsl.cell import CellFile
from pbd.dsl.files import TaskFile
from pbd.dsl.validate import InvalidFiles, load_task
from pbd.files import did_you_mean
from pbd.perception.camera import CalibrationError, CameraModel, load_camera
from pbd.perception.overlay import draw_detections
from pbd.perception.perceive import Perceiver, PerceptionResult, pose_to_dict
from pbd.perception.sources import OpenCVCamera, SourceError

DOWN = (1.0, 0.0, 0.0, 0.0)  # (x, y, z, w): the tool's z axis points at the table
MOVE_LIMIT_S = 30.0  # cell time allowed to reach a viewpoint
MOVE_SPEED = 0.5


def home_camera_pose(cell: CellFile, cell_dir: Path) -> np.ndarray:
    """world_T_camera with the robot at its home configuration."""
    robot = cell_robot(cell, cell_dir)
    tool = cell.robot.base.matrix() @ robot.frame_pose(robot.home, robot.flange_frame)
    return tool @ cell.camera.mount.matrix()


def _text(result: PerceptionResult, world_T_camera: np.ndarray) -> str:
    camera_T_world = geometry.invert(world_T_camera)
    lines = [
        describe_viewpoint(world_T_camera),
        f"{len(result.detections)} tag(s) detected, {len(result.observations)} object(s)",
    ]
    for o in result.observations:
        p = np.round(o.pose[:3, 3], 4) + 0.0  # + 0.0: no "-0.0000"
        yaw = np.degrees(np.arctan2(o.pose[1, 0], o.pose[0, 0]))
        dist = np.linalg.norm((camera_T_world @ o.pose)[:3, 3])
        lines.append(
            f"  {o.instance_id:24s} world ({p[0]:+.4f}, {p[1]:+.4f}, {p[2]:+.4f}) m  "
            f"yaw {yaw:+7.2f} deg  {dist:.3f} m away  tags {list(o.tag_ids)}  "
            f"reprojection {o.reprojection_error_px:.3f} px"
        )
    for d in result.unknown:
        lines.append(f"  unknown tag {d.family}:{d.tag_id} (not in the cell's object types)")
    for d, why in result.rejected:
        lines.append(f"  rejected tag {d.family}:{d.tag_id}: {why}")
    return "\n".join(lines)


def perceive(
    cell: Annotated[Path, typer.Option("--cell", help="cell file")],
    frame_file: Annotated[
        Path | None, typer.Option("--frame", help="perceive this image file instead")
    ] = None,
    camera: Annotated[int | None, typer.Option("--camera", help="OpenCV camera index")] = None,
    from_: Annotated[
        str | None,
        typer.Option(
            "--from",
            help="look from this TCP pose first: a pose of --task, or X,Y,Z (world, m) "
            "with the tool pointing down (moves the robot)",
        ),
    ] = None,
    configuration: Annotated[
        str | None,
        typer.Option(
            "--configuration", help="look from this named configuration first (moves the robot)"
        ),
    ] = None,
    task: Annotated[
        Path | None, typer.Option("--task", help="task file whose poses --from may name")
    ] = None,
    calibration: Annotated[
        Path | None, typer.Option("--calibration", help="OpenCV or ROS camera_info file")
    ] = None,
    image_out: Annotated[
        Path | None, typer.Option("--image", help="write the frame with the detections drawn")
    ] = None,
    save_image: Annotated[
        Path | None, typer.Option("--save-image", help="write the frame used, as it was")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print one JSON object")] = False,
) -> None:
    """Detect tags and estimate object poses: from a file, a camera, or the cell's camera."""
    if frame_file is not None and camera is not None:
        fail_usage("give --frame or --camera, not both")
    if from_ is not None and configuration is not None:
        fail_usage("give --from or --configuration, not both")
    if (from_ or configuration) and (frame_file is not None or camera is not None):
        fail_usage("--from and --configuration move the cell's robot: they look through its camera")
    for path in (cell, frame_file, calibration, task):
        if path is not None and not path.is_file():
            fail_usage(f"{path}: no such file{did_you_mean(path)}")
    for path, option in ((image_out, "--image"), (save_image, "--save-image")):
        check_output(path, option)
        if path is not None and not cv2.haveImageWriter(str(path)):
            fail_usage(f"{option} {path}: give an image suffix (.png, .jpg, ...)")
    try:
        cell_file, objects, _ = load_cell(cell)
        task_file = load_task(task)[0].task if task is not None else None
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
    if frame_file is not None or camera is not None:
        frame, source = _external_frame(frame_file, camera)
        world_T_camera = home_camera_pose(cell_file, cell.parent)
    else:
        frame, world_T_camera, source = _cell_frame(
            cell_file, cell, objects, task_file, from_, configuration
        )
    if frame.shape[:2] != (model.height, model.width):
        fail_usage(
            f"{source} is {frame.shape[1]}x{frame.shape[0]} but the camera model is "
            f"{model.width}x{model.height}"
        )
    warm_kernels()
    result = Perceiver(model, tag_table(objects), surface_z=TABLE_Z).perceive(frame, world_T_camera)
    if as_json:
        doc = {"source": source, "world_T_camera": pose_to_dict(world_T_camera)}
        typer.echo(json.dumps({**doc, **result.to_dict()}, indent=2))
    else:
        typer.echo(f"{source}:")
        typer.echo(_text(result, world_T_camera))
    if save_image is not None:
        write_output(save_image, _encode(save_image, frame), "the frame")
    if image_out is not None:
        write_output(image_out, _encode(image_out, draw_detections(frame, result)), "the image")
    raise typer.Exit(EXIT_OK)


def _encode(path: Path, image: np.ndarray) -> bytes:
    ok, data = cv2.imencode(path.suffix, image)
    if not ok:
        fail_usage(f"{path}: OpenCV cannot encode a {path.suffix} image")
    return data.tobytes()


def _external_frame(frame_file: Path | None, camera: int | None) -> tuple[np.ndarray, str]:
    """The grey frame of an image file or an OpenCV camera, and a name for it."""
    if frame_file is not None:
        frame = cv2.imread(str(frame_file), cv2.IMREAD_GRAYSCALE)
        if frame is None:
            fail_usage(f"{frame_file}: not an image OpenCV can read")
        return frame, str(frame_file)
    try:
        source = OpenCVCamera(camera)
        frame, _ = source.read()
        source.close()
    except SourceError as exc:
        fail_usage(str(exc))
    return frame, f"camera {camera}"


def _cell_frame(cell_file: CellFile, cell: Path, objects, task: TaskFile | None, from_, name):
    """A frame of the cell's camera, from home or from the viewpoint asked for."""
    try:
        opened = open_cell(cell_file, objects, cell.parent)
    except (CellError, ValueError, OSError) as exc:
        fail_usage(f"cannot build the cell from {cell}: {exc}")
    try:
        where = "home"
        if name is not None:
            q = _configuration(cell_file, opened, task, name)
            if not opened.arm.model.within_limits(q):
                typer.echo("error: that configuration is outside the joint limits", err=True)
                raise typer.Exit(EXIT_INVALID)
            _move(opened, _transfer(cell_file, cell, objects, opened, JointGoal(q)))
            where = f"configuration {name}"
        elif from_ is not None:
            target, where = _viewpoint(opened, task, from_)
            _move(opened, _transfer(cell_file, cell, objects, opened, target))
        shot = opened.camera.capture()
        return shot.image, shot.world_T_camera, f"{cell_file.name} camera from {where}"
    finally:
        opened.close()


def _configuration(cell_file: CellFile, cell: Cell, task: TaskFile | None, name: str):
    if task is not None and name in task.configurations:
        return np.asarray(task.configurations[name].joints, dtype=float)
    known = cell_configurations(cell_file, cell.arm.model)
    if name not in known:
        names = sorted({*known, *(task.configurations if task else {})})
        fail_usage(f"--configuration {name!r}: not a configuration; known: {', '.join(names)}")
    return known[name]


def _viewpoint(cell: Cell, task: TaskFile | None, spec: str) -> tuple[np.ndarray, str]:
    """world_T_tcp of ``--from``, and how to name it in the output."""
    parts = spec.split(",")
    if len(parts) == 3:
        try:
            xyz = [float(p) for p in parts]
        except ValueError:
            xyz = None
        if xyz is not None:
            target = geometry.transform(geometry.quat_to_matrix(*DOWN), xyz)
            return target, f"({xyz[0]:g}, {xyz[1]:g}, {xyz[2]:g}) m looking down"
    if task is None:
        fail_usage(f"--from {spec!r}: give X,Y,Z in metres, or a pose name with --task FILE")
    if spec not in task.poses:
        known = ", ".join(sorted(task.poses)) or "none"
        fail_usage(f"--from {spec!r}: the task has no pose of that name; its poses: {known}")
    pose = task.poses[spec]
    frames = {"world": np.eye(4), "base": cell.arm.world_T_base}
    if pose.frame not in frames:
        fail_usage(f"--from {spec}: its frame {pose.frame!r} is not world or base")
    return frames[pose.frame] @ pose.matrix(), f"pose {spec}"


def _transfer(
    cell_file: CellFile, cell_path: Path, objects, cell: Cell, target: np.ndarray | JointGoal
) -> Goal:
    """The viewpoint as the run moves there: solved with the run's IK, checked against the
    table and the cell's obstacles (the objects are not known yet) and planned around what
    blocks it; exit 1 naming why when it cannot be made."""
    guard = MotionGuard.from_cell(cell_file, cell_path.parent, objects, cell.robot)
    arm = cell.arm
    scene = guard.scene([], arm.tcp_pose(), width=cell.gripper.status().width_m)
    try:
        if isinstance(target, JointGoal):
            return guard.transfer_to_joints(scene, arm.state().q, target.q, speed=MOVE_SPEED).goal
        return guard.transfer(scene, arm.state().q, target, speed=MOVE_SPEED).goal
    except TransferRefused as refused:
        typer.echo(f"error: the arm cannot move to that viewpoint: {refused}", err=True)
        raise typer.Exit(EXIT_INVALID) from None


def _move(cell: Cell, goal: Goal) -> None:
    """Drive the arm to ``goal`` and let it settle; exit 1 when it cannot get there."""
    try:
        cell.arm.set_goal(goal)
    except GoalRejected as exc:
        typer.echo(f"error: the arm refuses that viewpoint: {exc}", err=True)
        raise typer.Exit(EXIT_INVALID) from None
    deadline = cell.clock.now() + MOVE_LIMIT_S
    while not cell.arm.progress().arrived:
        if cell.clock.now() > deadline:
            p = cell.arm.progress()
            far = (
                f"{np.degrees(p.joint_error):.1f} deg from its joint goal"
                if p.joint_error > 0.0
                else f"{p.position_error * 1000:.1f} mm, {np.degrees(p.orientation_error):.1f}"
                " deg away"
            )
            typer.echo(
                f"error: the arm did not reach that viewpoint in {MOVE_LIMIT_S:g} s (still {far})",
                err=True,
            )
            raise typer.Exit(EXIT_INVALID)
        cell.clock.wait(0.02)


def register(app: typer.Typer) -> None:
    app.command()(perceive)
