"""Whole tasks on the in-test backend: the engine needs nothing of a cell but the interface.

The minimal backend is registered under its own name in the backend registry
(for these tests only) and chosen by a cell file's ``backend``, the way the
``franka`` and ``ros2`` backends will be. Its one box is the cell file's first
scene instance, tags included, so the real detector finds it in the rendered
frames and the real Grasp takes it.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable, Iterator
from importlib.metadata import EntryPoint
from pathlib import Path

import numpy as np
import pytest

from pbd.bt.engine import Engine, load_cell
from pbd.cell import registry
from pbd.cell.interfaces import CameraMount, GripperLimits, JointGoal, Table
from pbd.control.robot import RobotModel
from pbd.control.safety import SafetyLimits
from pbd.dsl.cell import BACKEND_GROUP, CellFile, backend_entry_points
from pbd.dsl.objects import ObjectType
from pbd.dsl.validate import load_task
from pbd.perception.camera import CameraModel
from pbd.perception.sim_camera import TagFace

from .minimal_backend import Box, MinimalCell
from .rigs import EXAMPLES, SIM_CELL

GO_HOME = EXAMPLES / "tasks" / "go_home.json"
HOME = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
TOOL_DOWN = {"x": 1.0, "y": 0.0, "z": 0.0, "w": 0.0}


def first_instance_box(cell: CellFile, objects: dict[str, ObjectType]) -> Box:
    """The cell file's first scene instance as the minimal cell's box, with its tags."""
    instance = cell.scene.instances[0]
    otype = objects[instance.type]
    k = otype.instance_tag_ids.index(instance.tag_id)
    tags = tuple(
        TagFace(face.ids[k], face.size, face.pose.matrix(), face.family)
        for face in otype.tags
        if k < len(face.ids)
    )
    d = otype.dimensions
    return Box((d.x, d.y, d.z), instance.pose.matrix(), tags)


def build_minimal_cell(
    cell: CellFile, objects: dict[str, ObjectType], _base_dir: Path
) -> MinimalCell:
    """The minimal backend's builder: robot, table, limits, camera and box from the cell file."""
    robot = RobotModel.builtin(cell.robot.model)
    t, s, g, c = cell.scene.table, cell.safety, cell.gripper, cell.camera
    return MinimalCell(
        cell.name,
        robot,
        cell.robot.base.matrix(),
        robot.home,
        table=Table(t.size_x, t.size_y, t.center_x, t.center_y),
        safety=SafetyLimits(
            workspace_min=(t.center_x - t.size_x / 2, t.center_y - t.size_y / 2, 0.0),
            workspace_max=(t.center_x + t.size_x / 2, t.center_y + t.size_y / 2, s.max_height),
            max_linear_speed=s.max_tcp_speed,
            max_angular_speed=s.max_tcp_angular_speed,
            max_linear_accel=s.max_tcp_accel,
            max_angular_accel=s.max_tcp_angular_accel,
        ),
        gripper=GripperLimits(g.max_width, g.max_speed, g.max_force),
        box=first_instance_box(cell, objects),
        camera=CameraModel(c.width, c.height, c.fx, c.fy, c.cx, c.cy, tuple(c.distortion)),
        camera_mount=CameraMount(robot.flange_frame, c.mount.matrix()),
        control_rate_hz=cell.sim.control_rate_hz,
    )


MINIMAL = registry.Backend(build=build_minimal_cell)


@pytest.fixture
def minimal_engine(monkeypatch: pytest.MonkeyPatch) -> Iterator[Callable[[Path], Engine]]:
    """Engines on the example Panda cell file with its backend switched to ``minimal``."""
    # installed as a third party's backend is: an entry point in the pbd.backends group
    minimal = EntryPoint("minimal", f"{__name__}:MINIMAL", BACKEND_GROUP)
    monkeypatch.setitem(backend_entry_points(), "minimal", minimal)
    cell_file, objects, _ = load_cell(SIM_CELL)
    cell_file = cell_file.model_copy(update={"backend": "minimal"})
    engines: list[Engine] = []

    def make(task_path: Path) -> Engine:
        task, _ = load_task(task_path)
        engine = Engine(task, cell_file, objects, cell_dir=SIM_CELL.parent)
        engines.append(engine)
        return engine

    yield make
    for engine in engines:
        engine.close()


def test_go_home_runs_on_the_minimal_backend(minimal_engine) -> None:
    engine = minimal_engine(GO_HOME)
    cell = engine.cell
    assert isinstance(cell, MinimalCell)
    cell.arm.set_goal(JointGoal(cell.robot.home + np.array([0.3, 0.2, 0, 0.3, 0, -0.2, 0])))
    cell.clock.wait(3.0)  # start away from home, so the task has somewhere to go
    start = cell.arm.state().q

    report = engine.run()

    assert report.success, report.failure
    assert [(s.primitive, s.status) for s in report.steps] == [("Move", "success")] * 2
    assert np.max(np.abs(cell.arm.state().q - np.array(HOME))) <= 0.002
    assert np.max(np.abs(start - np.array(HOME))) > 0.2
    assert report.sim_time_s == pytest.approx(cell.clock.now(), abs=1e-3)


def test_a_tray_is_found_and_grasped_on_the_minimal_backend(minimal_engine, tmp_path: Path) -> None:
    (tmp_path / "objects").mkdir()
    shutil.copy(EXAMPLES / "objects" / "trays.json", tmp_path / "objects" / "trays.json")
    survey = {"frame": "world", "position": {"x": 0.45, "y": 0.05, "z": 0.62},
              "orientation": TOOL_DOWN}  # fmt: skip
    task = {
        "schema_version": 1,
        "kind": "task",
        "name": "pick_one_tray",
        "objects": [{"include": "objects/trays.json"}],
        "configurations": {"home": {"joints": HOME}},
        "poses": {"survey": survey},
        "steps": [
            {"type": "Move", "configuration": "home"},
            {"type": "Move", "to": "survey"},
            {"type": "Perceive", "objects": ["wafer_tray"]},
            {"type": "Grasp", "object": "wafer_tray"},
            {"type": "Move", "to": "survey"},
        ],
    }
    path = tmp_path / "pick_one_tray.json"
    path.write_text(json.dumps(task))
    engine = minimal_engine(path)
    cell: MinimalCell = engine.cell
    box_before = cell.gripper.box.pose.copy()

    report = engine.run()

    assert report.success, report.failure
    assert [s.primitive for s in report.steps] == ["Move", "Move", "Perceive", "Grasp", "Move"]
    status = cell.gripper.status()
    assert status.object_detected
    assert status.width_m == pytest.approx(0.06, abs=1e-3)  # the tray's width across the fingers
    lifted = cell.gripper.box.pose
    assert lifted[2, 3] > box_before[2, 3] + 0.3  # it came up with the gripper
    # it was taken where it lay: the grasp was on the tray, not beside it
    tcp_T_box = np.linalg.inv(cell.arm.tcp_pose()) @ lifted
    assert np.linalg.norm(tcp_T_box[:2, 3]) < 0.005
