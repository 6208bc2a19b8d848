"""Tasks that run on any arm of the cell: named configurations, the tool frame, the TCP.

The stacking example names the cell's ``home`` instead of writing a Panda joint
vector, and the cells give the gripper's TCP and the camera in the robot-
independent ``tool`` frame, so the same task runs on the Panda and on the UR5e
cell. Joint vectors that do not fit the cell's robot are located errors of
``pbd validate TASK --cell CELL`` (and of ``pbd run``, before it starts).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from pbd import geometry
from pbd.bt.engine import load_cell
from pbd.cell.cell_file import cell_configurations, tag_table
from pbd.cell.perception import CellPerception
from pbd.cell.registry import open_cell
from pbd.cell.robots import reach
from pbd.cli import app
from pbd.control.robot import TOOL_FRAME, RobotModel, builtin_urdf_path

from .helpers import PANDA_CELL, PLACEMENT_BAR_M, STACKING, edit, put, run
from .test_invariance import FIXTURE_CLEAR, LAYOUT

UR5E_CELL = "cells/sim_ur5e.json"
PANDA_HOME = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
LINE = re.compile(r"^(?P<file>.+?):(?P<line>\d+):(?P<column>\d+): error\[(?P<code>[a-z-]+)\]: ")


def _validate(*args: str | Path) -> tuple[int, list[tuple[str, int, int, str, str]]]:
    """Exit code and the error lines ``(file, line, column, code, text)`` of ``pbd validate``."""
    result = CliRunner().invoke(app, ["validate", *map(str, args)])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    errors = []
    for text in result.stdout.splitlines():
        m = LINE.match(text)
        if m:
            errors.append((m["file"], int(m["line"]), int(m["column"]), m["code"], text))
    return result.exit_code, errors


def _line_of(path: Path, needle: str, after: str = "") -> int:
    """1-based line of the first ``needle`` at or after the first ``after`` in a file."""
    lines = path.read_text(encoding="utf-8").splitlines()
    start = next(i for i, t in enumerate(lines) if after in t) if after else 0
    return next(i for i in range(start, len(lines)) if needle in lines[i]) + 1


# -- the stacking task on both arms ---------------------------------------------------------


@pytest.mark.parametrize("cell", [PANDA_CELL, UR5E_CELL])
def test_the_example_is_clean_on_both_cells(examples: Path, cell: str) -> None:
    code, errors = _validate(examples / STACKING, "--cell", examples / cell)
    assert (code, errors) == (0, [])


def test_stacking_runs_unchanged_on_the_ur5e_cell(examples: Path) -> None:
    result = run(examples / STACKING, examples / UR5E_CELL)
    assert result.report.success, result.report.failure
    placements = result.report.placements
    assert len(placements) == 3
    for placement in placements:
        assert not placement["fell"], placement
        assert 0.0 <= placement["error_m"] <= PLACEMENT_BAR_M, placement
    world = result.engine.cell.world
    trays = sorted(
        (o for o in world.objects.values() if o.object_type == "wafer_tray"),
        key=lambda o: o.pose[2, 3],
    )
    assert [t.resting_on for t in trays] == ["stack_plate#20", *(t.instance_id for t in trays[:-1])]
    # it ended where it started: at the UR5e cell's home, a 6-joint configuration
    arm = result.engine.cell.arm
    assert arm.model.name == "ur5e"
    assert np.allclose(arm.q, result.engine.ctx.configurations["home"], atol=0.01)


def test_a_moved_and_turned_layout_runs_on_the_ur5e_cell(examples: Path) -> None:
    """The 6D-invariance layout of test_invariance, on the other arm."""
    cell = examples / "cells/ur5e_moved.json"
    cell.write_text((examples / UR5E_CELL).read_text(encoding="utf-8"), encoding="utf-8")

    def rearrange(data: dict) -> None:
        for (type_name, tag), (x, y, yaw) in LAYOUT.items():
            put(data, type_name, tag, x, y, yaw)
        put(data, "inspection_fixture", 30, *FIXTURE_CLEAR)

    edit(cell, rearrange)
    result = run(examples / STACKING, cell)
    assert result.report.success, result.report.failure
    assert len(result.report.placements) == 3
    assert all(p["error_m"] <= PLACEMENT_BAR_M for p in result.report.placements)


@pytest.mark.parametrize("cell", [PANDA_CELL, UR5E_CELL])
def test_the_camera_looks_down_at_the_survey_pose(examples: Path, cell: str) -> None:
    cell_file, objects, _ = load_cell(examples / cell)
    sim = open_cell(cell_file, objects, (examples / cell).parent)
    try:
        survey = geometry.transform(np.diag([1.0, -1.0, -1.0]), (0.45, 0.05, 0.62))
        solution = reach(sim.arm.model, sim.arm.world_T_base, survey)
        assert solution.success
        sim.arm.q = solution.q
        assert np.allclose(sim.arm.tcp_pose(), survey, atol=1e-4)
        camera = sim.camera.pose()
        assert camera[:3, 2] @ np.array([0.0, 0.0, -1.0]) > np.cos(np.radians(0.5))
        # the mount is the same on both arms: 60 mm along the tool's x, 30 mm along its z
        tool = sim.arm.frame_pose(TOOL_FRAME)
        assert np.allclose(geometry.invert(tool) @ camera[:, 3], [0.06, 0.0, 0.03, 1.0])
        eyes = CellPerception(sim.camera, tag_table(objects))
        seen = {o.instance_id for o in eyes.observe()}
        assert {"wafer_tray#1", "wafer_tray#2", "wafer_tray#3", "stack_plate#20"} <= seen
    finally:
        sim.close()


def test_the_tool_frame_points_out_of_the_flange_on_every_builtin() -> None:
    panda, ur5e = RobotModel.builtin("panda"), RobotModel.builtin("ur5e")
    rng = np.random.default_rng(3)
    for robot, vendor in ((panda, "panda_link8"), (ur5e, "tool0")):
        for _ in range(5):
            q = rng.uniform(robot.q_min, robot.q_max)
            assert np.allclose(robot.frame_pose(q, TOOL_FRAME), robot.frame_pose(q, vendor))
    # the UR5e's URDF flange frame has x out of the flange, its tool frame z
    q = rng.uniform(ur5e.q_min, ur5e.q_max)
    assert np.allclose(ur5e.frame_pose(q, "tool")[:3, 2], ur5e.frame_pose(q, "flange")[:3, 0])
    # the default TCP is the Franka Hand's, which is what panda_tcp is in the Panda URDF
    assert np.allclose(panda.fk(q := panda.home), panda.frame_pose(q, "panda_tcp"), atol=1e-12)


def test_a_tcp_given_in_the_cell_becomes_the_models_tcp(examples: Path) -> None:
    cell = examples / "cells/tcp_shifted.json"
    cell.write_text((examples / UR5E_CELL).read_text(encoding="utf-8"), encoding="utf-8")
    edit(cell, lambda d: d["robot"].update(tcp={
        "frame": "tool",
        "position": {"x": 0.0, "y": 0.0, "z": 0.2},
        "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
    }))  # fmt: skip
    cell_file, objects, _ = load_cell(cell)
    sim = open_cell(cell_file, objects, cell.parent)
    try:
        tool_T_tcp = geometry.invert(sim.arm.frame_pose(TOOL_FRAME)) @ sim.arm.tcp_pose()
        assert np.allclose(tool_T_tcp, geometry.transform(np.eye(3), (0.0, 0.0, 0.2)))
    finally:
        sim.close()
        cell.unlink()


# -- joint vectors against the cell's robot -------------------------------------------------


def test_a_panda_joint_vector_is_a_located_error_on_the_ur5e_cell(examples: Path) -> None:
    task = examples / "panda_home.json"
    task.write_text((examples / STACKING).read_text(encoding="utf-8"), encoding="utf-8")

    def change(d: dict) -> None:
        d["configurations"] = {"home": {"joints": PANDA_HOME}}
        d["steps"].insert(1, {"type": "Move", "joints": PANDA_HOME})

    edit(task, change)
    code, errors = _validate(task, "--cell", examples / UR5E_CELL)
    assert code == 1
    located = {re.search(r"\(at (/[^)]*)\)$", e[4])[1]: e for e in errors}
    assert sorted(located) == ["/configurations/home/joints", "/steps/1/joints"]
    assert [e[3] for e in errors] == ["joint-count", "joint-count"]
    assert all("expected 6 joint positions for ur5e, found 7" in e[4] for e in errors)
    assert located["/configurations/home/joints"][1] == _line_of(
        task, '"joints"', after='"configurations"'
    )
    assert located["/steps/1/joints"][1] == _line_of(task, '"joints"', after='"steps"')
    # the same file fits the Panda cell
    assert _validate(task, "--cell", examples / PANDA_CELL) == (0, [])
    # and pbd run refuses it before it starts, with the same located error
    result = CliRunner().invoke(app, ["run", str(task), "--cell", str(examples / UR5E_CELL)])
    assert result.exit_code == 1
    assert "error[joint-count]" in result.stdout + result.stderr


def test_a_joint_outside_the_limits_is_a_located_error(examples: Path) -> None:
    task = examples / "elbow_out.json"
    task.write_text((examples / STACKING).read_text(encoding="utf-8"), encoding="utf-8")
    far = [0.0, -1.57, 3.5, -1.57, -1.57, 0.0]  # the UR5e's elbow stops at ±π
    edit(task, lambda d: d["steps"].insert(1, {"type": "Move", "joints": far}))
    code, errors = _validate(task, "--cell", examples / UR5E_CELL)
    assert code == 1
    assert [e[3] for e in errors] == ["joint-limits"]
    assert "joint 3 (elbow_joint) is 3.5000 rad" in errors[0][4]
    assert "(at /steps/1/joints)" in errors[0][4]


def test_a_cell_configuration_is_checked_in_the_cell_file(examples: Path) -> None:
    cell = examples / "cells/ur5e_panda_home.json"
    cell.write_text((examples / UR5E_CELL).read_text(encoding="utf-8"), encoding="utf-8")
    edit(cell, lambda d: d.update(configurations={"home": {"joints": PANDA_HOME}}))
    code, errors = _validate(examples / STACKING, "--cell", cell)
    assert code == 1
    assert [(Path(e[0]).name, e[3]) for e in errors] == [(cell.name, "joint-count")]
    assert "(at /configurations/home/joints)" in errors[0][4]
    assert errors[0][1] == _line_of(cell, '"joints"', after='"configurations"')
    # the cell alone says the same
    assert [e[3] for e in _validate(cell)[1]] == ["joint-count"]


def test_a_missing_cell_configuration_is_a_located_error(examples: Path) -> None:
    task = examples / "park.json"
    task.write_text((examples / STACKING).read_text(encoding="utf-8"), encoding="utf-8")
    edit(task, lambda d: d["steps"].append({"type": "Move", "configuration": "park"}))
    pointer = "/steps/5/configuration"
    # without a cell it may be the cell's
    assert _validate(task) == (0, [])
    code, errors = _validate(task, "--cell", examples / UR5E_CELL)
    assert code == 1
    assert [e[3] for e in errors] == ["unknown-configuration"]
    assert f"(at {pointer})" in errors[0][4]
    assert "defined neither by the task" in errors[0][4] and "(its: home)" in errors[0][4]
    assert errors[0][1] == _line_of(task, '"park"')
    # a cell that has it makes the task valid
    park = [0.3, -1.4, 1.4, -1.5708, -1.5708, 0.0]
    cell = examples / "cells/ur5e_park.json"
    cell.write_text((examples / UR5E_CELL).read_text(encoding="utf-8"), encoding="utf-8")
    edit(cell, lambda d: d.update(configurations={"park": {"joints": park}}))
    assert _validate(task, "--cell", cell) == (0, [])


def test_task_configurations_override_the_cells(examples: Path) -> None:
    """A task's own ``home`` wins over the cell's; other names come from the cell."""
    own_home = [0.2, -1.5, 1.5, -1.5708, -1.5708, 0.0]
    park = [-0.3, -1.4, 1.4, -1.5708, -1.5708, 0.0]
    cell = examples / "cells/ur5e_override.json"
    cell.write_text((examples / UR5E_CELL).read_text(encoding="utf-8"), encoding="utf-8")
    edit(cell, lambda d: d.update(configurations={"park": {"joints": park}}))
    task = examples / "own_home.json"
    steps = [{"type": "Move", "configuration": "park"}, {"type": "Move", "configuration": "home"}]
    own = {"home": {"joints": own_home}}
    doc = {"schema_version": 1, "kind": "task", "name": "own", "configurations": own}
    task.write_text(json.dumps({**doc, "steps": steps}), encoding="utf-8")
    assert _validate(task, "--cell", cell) == (0, [])
    cell_file, _, _ = load_cell(cell)
    result = run(task, cell)
    assert result.report.success, result.report.failure
    q = result.engine.cell.arm.q
    assert np.allclose(q, own_home, atol=0.005)
    visited = cell_configurations(cell_file, result.engine.cell.arm.model)
    assert set(visited) == {"home", "park"}
    assert not np.allclose(visited["home"], own_home)


def test_a_urdf_robot_keeps_its_tcp_frame(examples: Path) -> None:
    """A URDF path is not a built-in: its TCP is ``tcp_frame``, its mount frame the same."""
    cell = examples / "cells/urdf_arm.json"
    cell.write_text((examples / UR5E_CELL).read_text(encoding="utf-8"), encoding="utf-8")
    (examples / "cells/arm.urdf").write_text(
        builtin_urdf_path("ur5e").read_text(encoding="utf-8"), encoding="utf-8"
    )
    edit(cell, lambda d: d["robot"].update(model="arm.urdf", tcp_frame="tool0"))
    cell_file, objects, _ = load_cell(cell)
    sim = open_cell(cell_file, objects, cell.parent)
    try:
        arm = sim.arm
        assert arm.model.nq == 6 and arm.model.tcp_frame == "tool0"
        assert np.allclose(arm.tcp_pose(), arm.frame_pose("tool0"))
        mount = cell_file.camera.mount.matrix()
        assert np.allclose(sim.camera_pose(), arm.frame_pose("tool0") @ mount)
    finally:
        sim.close()
