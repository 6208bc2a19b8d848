"""A whole task on the in-test backend: the engine needs nothing of a cell but the interface.

The minimal backend is registered under its own name in the backend registry
(for this test only) and chosen by a cell file's ``backend``, the way the
``franka`` and ``ros2`` backends will be.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pbd.bt.engine import Engine, load_cell
from pbd.cell import registry
from pbd.cell.interfaces import CameraMount, GripperLimits, JointGoal, Table
from pbd.control.robot import RobotModel
from pbd.control.safety import SafetyLimits
from pbd.dsl.cell import CellFile
from pbd.dsl.validate import load_task
from pbd.perception.camera import CameraModel

from .minimal_backend import Box, MinimalCell
from .rigs import EXAMPLES, MINIMAL_BOX, SIM_CELL

GO_HOME = EXAMPLES / "tasks" / "go_home.json"


def build_minimal_cell(cell: CellFile, _objects: dict, _base_dir: Path) -> MinimalCell:
    """The minimal backend's builder: robot, table, limits and camera from the cell file."""
    robot = RobotModel.builtin(cell.robot.model)
    t, s, g, c = cell.scene.table, cell.safety, cell.gripper, cell.camera
    lo = (t.center_x - t.size_x / 2, t.center_y - t.size_y / 2, 0.0)
    hi = (t.center_x + t.size_x / 2, t.center_y + t.size_y / 2, s.max_height)
    return MinimalCell(
        cell.name,
        robot,
        cell.robot.base.matrix(),
        robot.home,
        table=Table(t.size_x, t.size_y, t.center_x, t.center_y),
        safety=SafetyLimits(
            workspace_min=lo,
            workspace_max=hi,
            max_linear_speed=s.max_tcp_speed,
            max_angular_speed=s.max_tcp_angular_speed,
            max_linear_accel=s.max_tcp_accel,
            max_angular_accel=s.max_tcp_angular_accel,
        ),
        gripper=GripperLimits(g.max_width, g.max_speed, g.max_force),
        box=Box(MINIMAL_BOX.size, MINIMAL_BOX.pose.copy()),
        camera=CameraModel(c.width, c.height, c.fx, c.fy, c.cx, c.cy, tuple(c.distortion)),
        camera_mount=CameraMount(robot.flange_frame, c.mount.matrix()),
        control_rate_hz=cell.sim.control_rate_hz,
    )


def test_a_whole_task_runs_on_the_minimal_backend(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(registry.BACKENDS, "minimal", build_minimal_cell)
    task, _ = load_task(GO_HOME)
    cell_file, objects, _ = load_cell(SIM_CELL)
    cell_file = cell_file.model_copy(update={"backend": "minimal"})

    engine = Engine(task, cell_file, objects, cell_dir=SIM_CELL.parent)
    assert isinstance(engine.cell, MinimalCell)
    cell = engine.cell
    cell.arm.set_goal(JointGoal(cell.robot.home + np.array([0.3, 0.2, 0, 0.3, 0, -0.2, 0])))
    cell.clock.wait(3.0)  # start away from home, so the task has somewhere to go
    start = cell.arm.state().q
    with engine:
        report = engine.run()

    assert report.success, report.failure
    assert [s.primitive for s in report.steps] == ["Move", "Move"]
    assert all(s.status == "success" for s in report.steps)
    home = np.array(task.task.configurations["home"].joints)
    assert np.max(np.abs(cell.arm.state().q - home)) <= 0.002
    assert np.max(np.abs(start - home)) > 0.2
    assert report.sim_time_s == pytest.approx(cell.clock.now(), abs=1e-3)
