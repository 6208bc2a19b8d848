"""The ``sim`` backend built from a cell file: the scene block says what is on the table."""

from __future__ import annotations

from pathlib import Path

from pbd.cell.cell_file import cell_configurations, cell_robot, fits, safety_limits, table_of
from pbd.cell.interfaces import CameraMount, GripperLimits, TagFaceSpec
from pbd.cell.perturbation import CellPerturbation
from pbd.cell.registry import Backend
from pbd.cell.sim.cell import SimCell
from pbd.cell.sim.world import SimObject, SimWorld
from pbd.dsl.cell import CalibrationBoard, CellFile
from pbd.dsl.objects import ObjectType
from pbd.perception.board import AprilGrid
from pbd.perception.camera import CameraModel
from pbd.perception.sim_camera import SimObject as SceneObject


def sim_object(instance_id: str, otype: ObjectType, tag_id: int, pose) -> SimObject:
    """A world object of a type; instance k of a type carries the k-th id of each tag face."""
    k = otype.instance_tag_ids.index(tag_id)
    faces = [
        TagFaceSpec(face.ids[k], face.family, face.size, face.pose.matrix())
        for face in otype.tags
        if k < len(face.ids)
    ]
    d = otype.dimensions
    return SimObject(instance_id, otype.name, (d.x, d.y, d.z), pose, faces)


def board_object(spec: CalibrationBoard) -> SceneObject:
    """The calibration board as the camera renders it."""
    grid = AprilGrid(spec.rows, spec.cols, spec.tag_size, spec.spacing, spec.family, spec.first_id)
    return grid.sim_object(spec.pose.matrix())


def build_sim_cell(
    cell: CellFile,
    objects: dict[str, ObjectType],
    base_dir: Path,
    perturbation: CellPerturbation | None = None,
) -> SimCell:
    """The simulated cell a cell file describes, at its home configuration; with a
    ``perturbation``, its truth departs from the file's calibration as that says."""
    robot = cell_robot(cell, base_dir)
    for name, q in cell_configurations(cell, robot).items():
        if not fits(robot, q):
            raise ValueError(
                f"cell configuration {name!r} does not fit {robot.name} ({robot.nq} joints "
                "within their limits); `pbd validate TASK --cell CELL` shows where"
            )
    world = SimWorld(
        table_of(cell),
        [
            sim_object(f"{i.type}#{i.tag_id}", objects[i.type], i.tag_id, i.pose.matrix())
            for i in cell.scene.instances
        ],
    )
    g, c = cell.gripper, cell.camera
    return SimCell(
        cell.name,
        robot,
        cell.robot.base.matrix(),
        robot.home,
        world,
        gripper=GripperLimits(g.max_width, g.max_speed, g.max_force),
        camera=CameraModel(c.width, c.height, c.fx, c.fy, c.cx, c.cy, tuple(c.distortion)),
        camera_mount=CameraMount(robot.flange_frame, c.mount.matrix()),
        safety=safety_limits(cell),
        true_camera_mount=None if cell.sim.camera_mount is None else cell.sim.camera_mount.matrix(),
        props=[] if cell.sim.board is None else [board_object(cell.sim.board)],
        image_noise=cell.sim.image_noise,
        image_blur_px=cell.sim.image_blur_px,
        control_rate_hz=cell.sim.control_rate_hz,
        seed=cell.sim.seed,
        perturbation=perturbation,
        depth=c.depth,
    )


BACKEND = Backend(build=build_sim_cell, build_perturbed=build_sim_cell)
"""The ``sim`` backend's entry point (``pbd.backends``): nominal, or as a trial draws it."""
