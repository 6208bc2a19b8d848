"""The ``franka`` backend built from a cell file: its ``franka`` block says where the robot is."""

from __future__ import annotations

from pathlib import Path

from pbd.cell.cell_file import cell_robot, safety_limits, table_of
from pbd.cell.errors import CellError
from pbd.cell.franka.arm import FrankaArm, FrankaClock
from pbd.cell.franka.camera import NO_DEPTH, SourceCamera
from pbd.cell.franka.cell import FrankaCell
from pbd.cell.franka.limits import keep_within
from pbd.cell.franka.link_config import LinkConfig
from pbd.cell.franka.robot_link import RobotLink
from pbd.cell.interfaces import CameraMount, GripperLimits, GripperStatus
from pbd.cell.registry import Backend
from pbd.dsl.cell import CellFile
from pbd.dsl.objects import ObjectType
from pbd.perception.camera import CameraModel
from pbd.perception.sources import DepthSource, SourceError, open_source


class NoGripper:
    """A cell without a Hand (``franka.gripper: false``): commands fail clearly."""

    limits = GripperLimits(0.0, 0.0, 0.0, force_control=False, object_detection=False)

    def _refuse(self, *_args: object) -> None:
        raise CellError("this Franka cell has no gripper (franka.gripper is false)")

    move = grasp = stop = _refuse

    def status(self) -> GripperStatus:
        return GripperStatus(0.0, False, False, 0.0, fault="no gripper")


def link_config(cell: CellFile, base_dir: Path) -> LinkConfig:
    """What the link process needs, from the cell file."""
    f = cell.franka
    assert f is not None  # the cell file's validator requires the block
    load = f.load
    return LinkConfig(
        host=f.host,
        realtime=f.realtime,
        robot=f.robot,
        model=cell.robot.model,
        tcp_frame=cell.robot.tcp_frame,
        joints=None if cell.robot.joints is None else tuple(cell.robot.joints),
        tool_T_tcp=tuple(cell.robot.tcp.matrix().ravel()),
        model_dir=str(base_dir),
        world_T_base=tuple(cell.robot.base.matrix().ravel()),
        safety=safety_limits(cell),
        margin=(f.margins.velocity, f.margins.acceleration, f.margins.jerk),
        deadline_s=f.deadline_ms / 1000.0,
        load_mass=None if load is None else load.mass,
        load_com=(0.0, 0.0, 0.0) if load is None else tuple(load.center_of_mass.array()),
        load_inertia=(0.0,) * 9 if load is None else tuple(load.inertia),
        torque_thresholds=None if f.collision is None else tuple(f.collision.torque),
        force_thresholds=None if f.collision is None else tuple(f.collision.force),
    )


def build_franka_cell(cell: CellFile, objects: dict[str, ObjectType], base_dir: Path) -> FrankaCell:
    """Connect to the robot (and Hand) the cell file names; raises CellError if it cannot."""
    from pbd.cell.franka.gripper import FrankaHand

    f = cell.franka
    assert f is not None
    spec = cell.robot
    robot = cell_robot(cell, base_dir)
    config = link_config(cell, base_dir)
    keep_within(robot, config.command_limits())  # the limits the arm keeps, as in the link
    world_T_base = spec.base.matrix()
    safety = safety_limits(cell)
    c = cell.camera
    try:
        source = None if c.device is None else open_source(c.device, base_dir, c.width, c.height)
    except SourceError as exc:
        raise CellError(str(exc)) from exc
    if c.depth and source is not None and not isinstance(source, DepthSource):
        source.close()
        raise CellError(NO_DEPTH)
    link = RobotLink(config)
    try:
        g = cell.gripper
        limits = GripperLimits(g.max_width, g.max_speed, g.max_force)
        gripper = FrankaHand(f.host, limits, home=f.home_gripper) if f.gripper else NoGripper()
    except BaseException:
        link.close()
        raise
    arm = FrankaArm(link, robot, world_T_base, safety)
    clock = FrankaClock(link)
    camera = SourceCamera(
        source,
        CameraModel(c.width, c.height, c.fx, c.fy, c.cx, c.cy, tuple(c.distortion)),
        CameraMount(robot.flange_frame, c.mount.matrix()),
        arm.frame_pose,
        clock.now,
        depth=c.depth,
    )
    del objects  # a real cell's scene is what its camera sees, not a list in the file
    return FrankaCell(cell.name, link, arm, gripper, camera, clock, table_of(cell), safety)


BACKEND = Backend(build=build_franka_cell)
"""The ``franka`` backend's entry point (``pbd.backends``)."""
