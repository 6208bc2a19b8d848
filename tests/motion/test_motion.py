"""The motion scene, the planner and the proof of every motion (issue: the cell's geometry).

Real parts only: the shipped Panda's collision meshes, roboplan's RRT-Connect, the sim
cell; what a planned run did is checked again against an independent model of the arm
(:mod:`.independent`: the URDF's meshes as triangle meshes, not pbd's hulls).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from examples_copy import copy_examples_to
from typer.testing import CliRunner

from pbd.bt.engine import Engine
from pbd.cli import app
from pbd.control.robot import RobotModel
from pbd.control.safety import SafetyLimits
from pbd.motion.paths import RESOLUTION, through
from pbd.motion.planner import plan_transfer
from pbd.motion.robot_collision import finger_boxes, robot_collision
from pbd.motion.scene import Body, MotionScene
from pbd.motion.shapes import Box
from pbd.motion.trajectory import time_parameterize

from .independent import colliding_states

REPO = Path(__file__).resolve().parents[2]
SORTING = "sort_parts.json"
WALL_CELL = "cells/sim_sorting_wall.json"
HAND = finger_boxes(0.1034, (0.063, 0.204, 0.058), (0.022, 0.02, 0.0545), 0.0095, 0.04)


def _at(x: float, y: float, z: float) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, 3] = (x, y, z)
    return pose


TABLE = Body("table", Box((1.2, 1.0, 1.0)), _at(0.45, 0.0, -0.5), "table")
WALL = ((0.4, 0.02, 0.3), _at(0.5, 0.0, 0.15))
LEFT = np.array([-0.6, 0.3, 0.0, -2.0, 0.0, 2.3, 0.785])
RIGHT = np.array([0.6, 0.3, 0.0, -2.0, 0.0, 2.3, 0.785])


@pytest.fixture(scope="module")
def panda() -> RobotModel:
    return RobotModel.builtin("panda")


@pytest.fixture()
def examples(tmp_path: Path) -> Path:
    copy_examples_to(tmp_path / "examples")
    return tmp_path / "examples"


def _wall_scene(panda: RobotModel) -> MotionScene:
    wall = Body("wall", Box(WALL[0]), WALL[1])
    return MotionScene(robot_collision(panda, HAND), np.eye(4), [TABLE, wall], width=0.08)


def test_the_home_pose_is_clear_and_a_box_through_the_arm_is_named(panda: RobotModel) -> None:
    collision = robot_collision(panda, HAND)
    assert MotionScene(collision, np.eye(4), [TABLE]).contact(panda.home) is None
    elbow = panda.link_poses(panda.home)["panda_link4"][:3, 3]
    post = Body("post", Box((0.05, 0.05, 0.05)), _at(*elbow))
    found = MotionScene(collision, np.eye(4), [TABLE, post]).contact(panda.home)
    assert found is not None and found.body == "post" and found.depth > 0.01
    assert "panda_link" in found.part and "mm inside post" in found.describe()


def test_the_fingers_open_to_the_width_asked(panda: RobotModel) -> None:
    collision = robot_collision(panda, HAND)
    tcp = panda.fk(panda.home)
    between = Body("peg", Box((0.01, 0.05, 0.01)), tcp @ _at(0.0, 0.0, -0.02))
    closed = MotionScene(collision, np.eye(4), [TABLE, between], width=0.0)
    opened = MotionScene(collision, np.eye(4), [TABLE, between], width=0.08)
    assert closed.contact(panda.home) is not None
    assert opened.contact(panda.home) is None


def test_a_blocked_transfer_is_planned_and_its_path_is_clear_of_the_meshes(
    panda: RobotModel,
) -> None:
    scene = _wall_scene(panda)
    blocked = scene.first_contact(through([LEFT, RIGHT]))
    assert blocked is not None and blocked[1].body == "wall"
    plan = plan_transfer(scene, LEFT, RIGHT)
    assert plan.planned and plan.blocked_by is not None
    assert np.allclose(plan.waypoints[0], LEFT) and np.allclose(plan.waypoints[-1], RIGHT)
    assert scene.first_contact(through(plan.waypoints, RESOLUTION)) is None
    table = ((1.2, 1.0, 1.0), TABLE.pose)
    assert colliding_states(panda, [table, WALL], plan.waypoints) == 0
    trajectory = time_parameterize(panda, plan.waypoints, tcp_limits=SafetyLimits())
    times = np.linspace(0.0, trajectory.duration, 400)
    speeds = np.array([trajectory.sample(t)[1] for t in times])
    assert np.all(np.abs(speeds) <= panda.v_max + 1e-9)
    assert np.allclose(trajectory.sample(trajectory.duration + 1.0)[0], RIGHT)


def _validate(task: Path, cell: Path) -> tuple[int, dict]:
    result = CliRunner().invoke(
        app, ["validate", str(task), "--cell", str(cell), "--format", "json"]
    )
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    return result.exit_code, json.loads(result.stdout)


def test_the_wall_cell_validates_naming_its_planned_transfers(examples: Path) -> None:
    code, out = _validate(examples / SORTING, examples / WALL_CELL)
    assert code == 0, out
    planned = out["motions"]["planned"]
    assert any("pre-place" in p["motion"] and "bin_a#121" in p["motion"] for p in planned)
    assert all("inside wall" in p["motion"] for p in planned)
    assert out["motions"]["checked"] > 10


def test_the_wall_cell_runs_and_its_recorded_joints_are_clear(examples: Path) -> None:
    engine = Engine.load(examples / SORTING, examples / WALL_CELL, auto_confirm=True)
    assert np.allclose(engine.cell.arm.world_T_base, np.eye(4))
    recorded: list[np.ndarray] = []
    engine.cell.on_step = lambda cell: recorded.append(cell.arm.state().q.copy())
    try:
        report = engine.run()
    finally:
        engine.close()
    assert report.success, report.failure
    assert any("planned around it" in s.message for s in report.steps)
    assert len(report.placements) == 3
    assert all(p["error_m"] <= 0.001 for p in report.placements), report.placements
    cell = json.loads((examples / WALL_CELL).read_text())
    [wall] = cell["scene"]["obstacles"]
    size = tuple(wall["shape"]["size"][a] for a in "xyz")
    centre = _at(*(wall["pose"]["position"][a] for a in "xyz"))
    robot = engine.cell.robot
    self_pairs = robot_collision(robot, HAND).self_pairs
    assert colliding_states(robot, [(size, centre)], recorded[::5], self_pairs) == 0


def _closed_box_cell(examples: Path) -> Path:
    """The sorting cell with part_b#111 moved to a corner and shut in a tall box (four
    walls and a lid) that the arm's wrist fits in but cannot enter."""
    cell = json.loads((examples / "cells/sim_sorting.json").read_text())
    [part] = [i for i in cell["scene"]["instances"] if i["tag_id"] == 111]
    x, y = 0.62, 0.3
    part["pose"]["position"].update(x=x, y=y)
    half, height = 0.17, 0.6

    def box(name: str, cx: float, cy: float, cz: float, sx: float, sy: float, sz: float) -> dict:
        return {
            "name": name,
            "pose": {
                "frame": "world",
                "position": {"x": cx, "y": cy, "z": cz},
                "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
            },
            "shape": {"type": "box", "size": {"x": sx, "y": sy, "z": sz}},
        }

    t = 0.01
    cell["scene"]["obstacles"] = [
        box("north", x + half, y, height / 2, t, 2 * half, height),
        box("south", x - half, y, height / 2, t, 2 * half, height),
        box("east", x, y + half, height / 2, 2 * half, t, height),
        box("west", x, y - half, height / 2, 2 * half, t, height),
        box("lid", x, y, height + t / 2, 2 * half + t, 2 * half + t, t),
    ]
    path = examples / "cells/closed_box.json"
    path.write_text(json.dumps(cell))
    return path


def test_a_grasp_inside_a_closed_box_is_refused_at_its_step(examples: Path) -> None:
    code, out = _validate(examples / SORTING, _closed_box_cell(examples))
    assert code == 1
    found = [d for f in out["files"] for d in f["diagnostics"] if d["code"] == "motion"]
    assert found, out
    walls = ("north", "south", "east", "west", "lid")
    assert any(
        d["message"].startswith("moving to pre-grasp of part_b#111: ")
        and any(f"inside {w}" in d["message"] for w in walls)
        and d["pointer"] == "/steps/5/steps/0/object"
        for d in found
    ), found
    assert all(d["pointer"].startswith("/steps/") and d["line"] > 0 for d in found)


@pytest.mark.parametrize(
    ("change", "where", "expected"),
    [
        (lambda o: o["shape"]["size"].update(x=0.0), "/scene/obstacles/0/shape/size/x", "at least"),
        (lambda o: o["pose"]["position"].update(z=1e9), "/scene/obstacles/0/pose", "within"),
        (
            lambda o: o.update(shape={"type": "mesh", "file": "missing.stl"}),
            "/scene/obstacles/0/shape/file",
            "no mesh file",
        ),
    ],
    ids=["zero-size", "far-away", "missing-mesh"],
)
def test_bad_obstacles_get_located_errors(examples: Path, change, where, expected) -> None:
    path = examples / WALL_CELL
    cell = json.loads(path.read_text())
    change(cell["scene"]["obstacles"][0])
    path.write_text(json.dumps(cell, indent=2))
    result = CliRunner().invoke(app, ["validate", str(path), "--format", "json"])
    assert result.exit_code == 1, result.output
    diagnostics = [d for f in json.loads(result.stdout)["files"] for d in f["diagnostics"]]
    assert any(d["pointer"].startswith(where) and expected in d["message"] for d in diagnostics), (
        diagnostics
    )


def _near_base(examples: Path) -> tuple[Path, Path]:
    """The wafer task with wafer_tray#1 at (0.28, 0.00), close to the Panda's base, and the
    trays' pre-grasp 0.17 m up: a pose the PID used to stall 9.9 mm short of."""
    cell_path = examples / "cells/sim_panda.json"
    cell = json.loads(cell_path.read_text())
    for instance in cell["scene"]["instances"]:
        if instance["tag_id"] == 1:
            instance["pose"]["position"].update(x=0.28, y=0.0)
            instance["pose"]["orientation"] = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
    cell_path.write_text(json.dumps(cell))
    objects_path = examples / "objects/trays.json"
    objects = json.loads(objects_path.read_text())
    for otype in objects["objects"]:
        if otype["name"] == "wafer_tray":
            otype["grasp"]["pre_grasp"]["position"]["z"] = 0.17
    objects_path.write_text(json.dumps(objects))
    return examples / "wafer_tray_stacking.json", cell_path


def test_the_near_base_tray_validates_and_runs(examples: Path) -> None:
    task, cell = _near_base(examples)
    code, out = _validate(task, cell)
    assert code == 0, out
    engine = Engine.load(task, cell, auto_confirm=True)
    try:
        report = engine.run()
    finally:
        engine.close()
    assert report.success, report.failure
    assert len(report.placements) == 3
    assert all(p["error_m"] <= 0.001 for p in report.placements), report.placements


def test_perceive_reaches_the_viewpoint_near_the_base(examples: Path) -> None:
    result = CliRunner().invoke(
        app,
        ["perceive", "--cell", str(examples / "cells/sim_panda.json"), "--from", "0.28,0.0,0.17"],
    )
    assert result.exit_code == 0, result.output
    assert "(0.28, 0, 0.17) m looking down" in result.output


def test_a_nan_in_an_obstacle_is_a_located_error(examples: Path) -> None:
    """JSON has no NaN: the token is refused where it stands, the file is not read on."""
    path = examples / WALL_CELL
    cell = json.loads(path.read_text())
    cell["scene"]["obstacles"][0]["shape"]["size"]["x"] = float("nan")
    text = json.dumps(cell, indent=2)
    path.write_text(text)
    line = text[: text.index("NaN")].count("\n") + 1
    result = CliRunner().invoke(app, ["validate", str(path), "--format", "json"])
    assert result.exit_code == 1, result.output
    [d] = [d for f in json.loads(result.stdout)["files"] for d in f["diagnostics"]]
    assert d["code"] == "json-syntax" and d["line"] == line, d


def test_a_line_slowed_for_the_tcp_keeps_its_smooth_curve(panda: RobotModel) -> None:
    """Slowed to keep the TCP's limits, a line's profile still follows its spline: its joint
    velocity turns smoothly instead of stepping at every solved point."""
    from pbd.motion.paths import cartesian_line

    start = panda.fk(panda.home)
    end = start.copy()
    end[:3, 3] += (0.25, 0.1, -0.1)
    path = cartesian_line(panda, start, end, panda.home)
    assert path.reached and len(path.waypoints) > 10
    slow = SafetyLimits(max_linear_speed=0.05, max_linear_accel=0.2)
    trajectory = time_parameterize(panda, path.waypoints, tcp_limits=slow, stops=False)
    [profile] = trajectory.profiles
    assert profile.curve is not None
    times = np.arange(0.0, trajectory.duration, 0.002)
    tcp = np.array([panda.fk(trajectory.sample(t)[0])[:3, 3] for t in times])
    velocity = np.diff(tcp, axis=0) / 0.002
    acceleration = np.linalg.norm(np.diff(velocity, axis=0), axis=1) / 0.002
    assert np.max(np.linalg.norm(velocity, axis=1)) <= 0.05 * 1.05
    assert np.max(acceleration) <= 0.2 * 1.25


def test_a_straight_line_runs_at_the_tcps_limits(panda: RobotModel) -> None:
    """The TCP's speed and acceleration limits are the profile's own (a straight line
    solved at even steps has one TCP rate): the line takes the time the 1-DoF optimum at
    those limits takes, not that optimum slowed until its fastest instant fits."""
    from ruckig import InputParameter, Ruckig, Trajectory

    from pbd.motion.paths import cartesian_line

    start = panda.fk(panda.home)
    end = start.copy()
    end[:3, 3] += (0.0, 0.3, -0.15)
    path = cartesian_line(panda, start, end, panda.home)
    limits = SafetyLimits(max_linear_speed=0.5, max_linear_accel=2.0, max_linear_jerk=50.0)
    trajectory = time_parameterize(panda, path.waypoints, tcp_limits=limits, stops=False)
    given, optimal = InputParameter(1), Trajectory(1)
    given.current_position, given.target_position = [0.0], [float(np.linalg.norm(end - start))]
    given.max_velocity, given.max_acceleration, given.max_jerk = [0.5], [2.0], [50.0]
    Ruckig(1).calculate(given, optimal)
    assert optimal.duration <= trajectory.duration <= 1.05 * optimal.duration
    times = np.arange(0.0, trajectory.duration, 0.01)
    tcp = np.array([panda.fk(trajectory.sample(t)[0])[:3, 3] for t in times])
    speed = np.linalg.norm(np.diff(tcp, axis=0), axis=1) / 0.01
    assert 0.95 * 0.5 <= np.max(speed) <= 0.5 * 1.01


def test_a_transfer_ends_within_the_tolerance_a_move_asks(examples: Path) -> None:
    """A Move's tolerance is the trajectory's arrival bar, and the joints it ends at put
    the TCP well inside it (the IK solves to a quarter of it)."""
    from pbd.bt.engine import load_cell
    from pbd.bt.motion_guard import MotionGuard
    from pbd.cell.cell_file import cell_robot

    cell_path = examples / "cells/sim_panda.json"
    cell_file, objects, _ = load_cell(cell_path)
    robot = cell_robot(cell_file, cell_path.parent)
    guard = MotionGuard.from_cell(cell_file, cell_path.parent, objects, robot)
    scene = guard.scene([], robot.fk(robot.home), width=0.08)
    target = robot.fk(robot.home)
    target[:3, 3] += (0.05, 0.30, -0.20)  # far enough that the straight line may not do
    tight = (0.0002, 0.0005)
    done = guard.transfer(scene, robot.home, target, tolerance=tight)
    goal = done.goal
    assert (goal.position_tolerance, goal.orientation_tolerance) == tight
    end = robot.fk(goal.trajectory.end)
    assert np.linalg.norm(end[:3, 3] - target[:3, 3]) <= tight[0] / 2
    rotation = end[:3, :3].T @ target[:3, :3]
    assert np.arccos(np.clip((np.trace(rotation) - 1) / 2, -1, 1)) <= tight[1] / 2
