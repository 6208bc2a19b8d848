"""Building a cell backend from a cell file (the one place that knows both)."""

from __future__ import annotations

from pathlib import Path

from pbd.cell.arm import SimArm
from pbd.cell.camera import RenderedCamera
from pbd.cell.gripper import SimGripper
from pbd.cell.robots import load_robot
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


def build_sim_cell(cell: CellFile, objects: dict[str, ObjectType], base_dir: Path) -> SimCell:
    """The simulated cell a cell file describes, at its home configuration."""
    spec = cell.robot
    robot = load_robot(
        spec.model, base_dir, tcp_frame=spec.tcp_frame, joints=spec.joints, home=spec.home
    )
    home = robot.home if cell.robot.home is None else cell.robot.home
    arm = SimArm(robot, cell.robot.base.matrix(), home)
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
