"""Building a cell backend from a cell file (the one place that knows both)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pbd.cell.arm import SimArm
from pbd.cell.camera import RenderedCamera
from pbd.cell.gripper import SimGripper
from pbd.cell.robots import RobotModel, load_robot
from pbd.cell.sim import CameraMount, SimCell
from pbd.cell.world import SimObject, SimWorld, Table, TagFaceSpec
from pbd.dsl.cell import CellFile
from pbd.dsl.objects import ObjectType
from pbd.perception.camera import CameraModel


def sim_object(instance_id: str, otype: ObjectType, tag_id: int, pose) -> SimObject:
    """A world object of a type; instance k of a type carries the k-th id of every tag face."""
    index = otype.instance_tag_ids.index(tag_id)
    faces = [
        TagFaceSpec(
            face.ids[min(index, len(face.ids) - 1)], face.family, face.size, face.pose.matrix()
        )
        for face in otype.tags
    ]
    d = otype.dimensions
    return SimObject(instance_id, otype.name, (d.x, d.y, d.z), pose, faces)


def cell_robot(cell: CellFile, base_dir: Path) -> RobotModel:
    """The cell's robot model: its TCP at ``robot.tcp``, its home the cell's ``home``.

    A ``home`` that does not fit the robot is left out here (the model keeps its
    own); :mod:`pbd.bt.joint_checks` reports it with its location.
    """
    spec = cell.robot
    robot = load_robot(
        spec.model,
        base_dir,
        tcp_frame=spec.tcp_frame,
        joints=spec.joints,
        tool_T_tcp=spec.tcp.matrix(),
    )
    home = cell.configurations.get("home")
    if home is not None and fits(robot, home.joints):
        robot.home = np.asarray(home.joints, dtype=float)
    return robot


def fits(robot: RobotModel, joints) -> bool:
    """Whether a joint vector has the robot's joint count and lies within its limits."""
    q = np.asarray(joints, dtype=float)
    return q.shape == (robot.nq,) and robot.within_limits(q)


def cell_configurations(cell: CellFile, robot: RobotModel) -> dict[str, np.ndarray]:
    """The cell's named joint configurations; ``home`` is always one of them."""
    named = {name: np.asarray(c.joints, dtype=float) for name, c in cell.configurations.items()}
    return {"home": robot.home.copy(), **named}


def build_sim_cell(cell: CellFile, objects: dict[str, ObjectType], base_dir: Path) -> SimCell:
    """The simulated cell a cell file describes, at its home configuration."""
    robot = cell_robot(cell, base_dir)
    for name, q in cell_configurations(cell, robot).items():
        if not fits(robot, q):
            raise ValueError(
                f"cell configuration {name!r} does not fit {robot.name} ({robot.nq} joints "
                "within their limits); `pbd validate TASK --cell CELL` shows where"
            )
    arm = SimArm(robot, cell.robot.base.matrix(), robot.home)
    t = cell.scene.table
    world = SimWorld(
        Table(t.size_x, t.size_y, t.center_x, t.center_y),
        [
            sim_object(f"{i.type}#{i.tag_id}", objects[i.type], i.tag_id, i.pose.matrix())
            for i in cell.scene.instances
        ],
    )
    g = cell.gripper
    gripper = SimGripper(
        world,
        max_width=g.max_width,
        max_speed=g.max_speed,
        max_force=g.max_force,
    )
    c = cell.camera
    model = CameraModel(c.width, c.height, c.fx, c.fy, c.cx, c.cy, tuple(c.distortion))
    camera = RenderedCamera(
        world,
        model,
        noise_sigma=cell.sim.image_noise,
        blur_sigma_px=cell.sim.image_blur_px,
        seed=cell.sim.seed,
    )
    mount = CameraMount(robot.flange_frame, c.mount.matrix())
    return SimCell(
        arm,
        gripper,
        world,
        mount,
        camera,
        control_rate_hz=cell.sim.control_rate_hz,
        seed=cell.sim.seed,
    )
