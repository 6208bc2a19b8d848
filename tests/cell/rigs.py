"""One rig per backend: a cell and what the conformance suite must know of its set-up.

A new backend joins the suite by adding a builder to :data:`RIGS`: its cell,
the TCP pose where a known object sits between the open fingers (and that
object's width across them), a TCP pose with nothing between the fingers, and a
reachable target far enough from it for a long move. On real hardware those
poses are measured on the cell; here they come from the cell files.
"""

from __future__ import annotations

import importlib.util
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from pbd import geometry
from pbd.bt.engine import load_cell
from pbd.cell.interfaces import CameraMount, Cell, GripperLimits, Table
from pbd.cell.registry import open_cell
from pbd.control.robot import RobotModel
from pbd.control.safety import SafetyLimits
from pbd.dsl.cell import CellFile
from pbd.geometry import Matrix
from pbd.perception.camera import CameraModel

from .minimal_backend import Box, MinimalCell

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
SIM_CELL = EXAMPLES / "cells" / "sim_panda.json"
GRASPED_INSTANCE = "wafer_tray#1"

TOOL_DOWN = geometry.axis_angle((1, 0, 0), np.pi)
"""TCP z pointing at the table (a top grasp)."""


@dataclass
class Rig:
    """A cell under test and the set-up facts the suite needs."""

    backend: str
    cell: Cell
    control_period: float
    """The cell's control period, s: the resolution of its clock and of its stops."""
    home_q: np.ndarray
    grasp_tcp: Matrix
    """world_T_tcp with the object between the open fingers."""
    approach_tcp: Matrix
    """world_T_tcp straight above ``grasp_tcp``, clear of the object."""
    object_width: float
    """The object's width across the fingers at ``grasp_tcp``, m."""
    squeeze_force: float
    """A force the object takes without harm, N (well inside the gripper's limit)."""
    free_tcp: Matrix
    """world_T_tcp with nothing between the fingers."""
    target_tcp: Matrix
    """A reachable world_T_tcp at least 0.3 m from ``free_tcp`` (a long move)."""
    stop: Callable[[], None] = lambda: None
    """Ends what the rig started besides the cell (a peer process), after ``cell.close``."""
    settle_s: float | None = None
    """How long a stopping arm may take beyond its deceleration to read as at rest, s
    (a real arm's servo lag and measurement filter); None: five control periods."""
    gripper_accuracy: float = 0.0
    """How far settled fingers may be from a commanded width or an object's beyond the
    suite's own bounds, m: 0 for an ideal gripper; a servo's deadband, soft contacts."""
    wait_resolution_s: float | None = None
    """How far past a ``clock.wait``'s end the clock may read when the caller looks, s
    (a robot's clock runs on its own; its waits poll); None: one control period."""

    @property
    def settle(self) -> float:
        return 5 * self.control_period if self.settle_s is None else self.settle_s

    @property
    def wait_resolution(self) -> float:
        return self.control_period if self.wait_resolution_s is None else self.wait_resolution_s


def width_across_fingers(size: tuple[float, float, float], object_T_tcp: Matrix) -> float:
    """A box's extent along the TCP's closing (y) axis."""
    return float(2.0 * np.abs(object_T_tcp[:3, 1]) @ (np.array(size) / 2))


def sim_rig() -> Rig:
    """The example Panda cell; the grasp is a tray's taught grasp at its instance pose."""
    cell_file, objects, _ = load_cell(SIM_CELL)
    cell = open_cell(cell_file, objects, SIM_CELL.parent)
    return tray_rig("sim", cell, 1.0 / cell_file.sim.control_rate_hz)


def ros2_rig() -> Rig:
    """The example Panda cell on the ros2 backend; its robot and camera are rclpy nodes."""
    from .ros2.rig import Ros2Peer, ros2_cell_data

    peer = Ros2Peer(ros2_cell_data()).start()
    try:
        cell = peer.open_cell()
    except BaseException:
        peer.stop()
        raise
    cell_file, _, _ = load_cell(peer.cell_path)
    assert cell_file.ros2 is not None
    rig = tray_rig("ros2", cell, 1.0 / cell_file.ros2.control_rate_hz)
    rig.stop = peer.stop
    return rig


FRANKA_MODULES = ("pylibfranka", "ruckig", "franky_sim", "mujoco")


def franka_rig() -> Rig:
    """The example Panda cell on the franka backend, against franky-sim: its trays are
    boxes in MuJoCo's scene, its camera MuJoCo's hand camera, its Hand franky-sim's."""
    missing = [m for m in FRANKA_MODULES if importlib.util.find_spec(m) is None]
    if missing:
        pytest.skip(
            f"the franka extra is not installed ({', '.join(missing)}): pip install -e '.[franka]'"
        )
    from .franka.franky_rig import FrankySim, scene_command
    from .franka.mujoco_camera import MujocoHandCamera

    sim_cell, objects, _ = load_cell(SIM_CELL)
    sim = FrankySim(scene_command(sim_cell, objects), ready_port=1400).start()
    try:
        data = json.loads(SIM_CELL.read_text(encoding="utf-8"))
        data.pop("$schema", None)
        data["backend"] = "franka"
        # a simulator on a shared machine: no real-time kernel, and the client may be
        # paused for tens of ms of robot time
        data["franka"] = {"host": sim.host, "realtime": "ignore", "deadline_ms": 1000.0}
        data["gripper"]["max_speed"] = 0.05  # franky-sim's Hand
        data["objects"] = [{"include": str(EXAMPLES / "objects" / "trays.json")}]
        cell_file = CellFile.model_validate(data)
        cell = open_cell(cell_file, objects, SIM_CELL.parent)
    except BaseException:
        sim.stop()
        raise
    try:
        cell.camera.source = MujocoHandCamera(sim.host)  # type: ignore[attr-defined]
    except BaseException:
        cell.close()
        sim.stop()
        raise
    rig = tray_rig("franka", cell, 1e-3)  # libfranka's 1 kHz cycle
    rig.stop = sim.stop
    # measured on franky-sim: a stop reads as at rest ~60 ms after its deceleration ends
    # (the impedance servo's lag, the 10 ms mean of the measured velocity)
    rig.settle_s = 0.12
    # franky-sim's Hand is a P servo without integral (it stops up to ~1 mm short of a
    # width), and MuJoCo's soft contacts let a 20 N squeeze press a tray ~1.3 mm
    rig.gripper_accuracy = 0.002
    rig.wait_resolution_s = 0.005  # the robot's clock runs on: a wait's last sleep overshoots
    return rig


def tray_rig(backend: str, cell: Cell, control_period: float) -> Rig:
    """A rig on the example Panda cell's scene (whatever backend runs it)."""
    cell_file, objects, _ = load_cell(SIM_CELL)
    instance = next(
        i for i in cell_file.scene.instances if f"{i.type}#{i.tag_id}" == GRASPED_INSTANCE
    )
    tray = objects[instance.type]
    world_T_tray = instance.pose.matrix()
    tray_T_grasp = tray.grasp.grasp.matrix()
    d = tray.dimensions
    return Rig(
        backend=backend,
        cell=cell,
        control_period=control_period,
        home_q=cell.robot.home.copy(),
        grasp_tcp=world_T_tray @ tray_T_grasp,
        approach_tcp=world_T_tray @ tray.grasp.pre_grasp.matrix(),
        object_width=width_across_fingers((d.x, d.y, d.z), tray_T_grasp),
        squeeze_force=20.0,
        free_tcp=geometry.transform(TOOL_DOWN, (0.45, 0.0, 0.45)),
        target_tcp=geometry.transform(
            geometry.axis_angle((0, 0, 1), 0.5) @ TOOL_DOWN, (0.62, 0.28, 0.22)
        ),
    )


MINIMAL_BOX = Box(
    (0.05, 0.04, 0.03), geometry.transform(geometry.axis_angle((0, 0, 1), 0.4), (0.45, 0.2, 0.0))
)


def minimal_cell(box: Box) -> MinimalCell:
    """The in-test backend: a Panda at a table, one box on it, a small camera on the flange."""
    robot = RobotModel.builtin("panda")
    return MinimalCell(
        "minimal",
        robot,
        np.eye(4),
        robot.home,
        table=Table(1.2, 1.0, 0.45, 0.0),
        safety=SafetyLimits((-0.15, -0.5, 0.0), (1.05, 0.5, 0.8), max_linear_speed=0.4),
        gripper=GripperLimits(max_width=0.08, max_speed=0.1, max_force=60.0),
        box=box,
        camera=CameraModel(320, 240, 300.0, 300.0, 159.5, 119.5),
        camera_mount=CameraMount(robot.flange_frame, geometry.transform(None, (0.06, 0.0, 0.03))),
    )


def minimal_rig() -> Rig:
    box = Box(MINIMAL_BOX.size, MINIMAL_BOX.pose.copy())
    cell = minimal_cell(box)
    box_T_grasp = geometry.transform(TOOL_DOWN, (0.0, 0.0, box.size[2] / 2))
    return Rig(
        backend="minimal",
        cell=cell,
        control_period=cell.clock.period,
        home_q=cell.robot.home.copy(),
        grasp_tcp=box.pose @ box_T_grasp,
        approach_tcp=box.pose @ geometry.transform(TOOL_DOWN, (0.0, 0.0, 0.1)),
        object_width=width_across_fingers(box.size, box_T_grasp),
        squeeze_force=20.0,
        free_tcp=geometry.transform(TOOL_DOWN, (0.45, -0.1, 0.45)),
        target_tcp=geometry.transform(
            geometry.axis_angle((0, 0, 1), -0.5) @ TOOL_DOWN, (0.6, -0.3, 0.2)
        ),
    )


RIGS: dict[str, Callable[[], Rig]] = {
    "sim": sim_rig,
    "minimal": minimal_rig,
    "ros2": ros2_rig,
    "franka": franka_rig,
}
"""Backend name -> rig builder: every entry runs the whole conformance suite."""
