"""Passing a via-point without stopping (issue: cycle time, "no stop where none is needed").

A motion that may be blended (a Grasp's retreat, a Move to a pose) is taken over by the
next one before the arm slows for its end: the corner between the two straight TCP lines
is rounded, proven clear, and timed from the state the first motion is in. On the real
Panda model with the sim cell's limits; the controller is the shared arm controller.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from pbd.bt.motion_guard import MotionGuard
from pbd.cell.arm_control import ArmController
from pbd.cell.interfaces import TrajectoryGoal
from pbd.control.robot import RobotModel
from pbd.control.safety import SafetyLimits
from pbd.geometry import axis_angle, rotation_angle
from pbd.motion.blend import round_corner
from pbd.motion.paths import CARTESIAN_STEP
from pbd.motion.robot_collision import finger_boxes, robot_collision
from pbd.motion.scene import Body, MotionScene
from pbd.motion.shapes import Box

HAND = finger_boxes(0.1034, (0.063, 0.204, 0.058), (0.022, 0.02, 0.0545), 0.0095, 0.04)
LIMITS = SafetyLimits(
    max_linear_speed=0.5, max_linear_accel=2.0, max_linear_jerk=50.0, max_angular_accel=8.0
)
RISE, ACROSS, RADIUS = 0.1, 0.3, 0.03
PERIOD = 0.002


def _at(x: float, y: float, z: float) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, 3] = (x, y, z)
    return pose


@pytest.fixture(scope="module")
def panda() -> RobotModel:
    return RobotModel.builtin("panda")


def _guard(panda: RobotModel) -> MotionGuard:
    collision = robot_collision(panda, HAND)
    return MotionGuard(panda, np.eye(4), collision, [], {}, LIMITS)


def _corner(panda: RobotModel, bodies: list[Body] = (), *, turn: float = 0.0, speed=1.0):
    """A retreat straight up into a transfer across (turning the tool ``turn`` rad about
    the vertical), as a Grasp into a Place makes them."""
    guard = _guard(panda)
    scene = MotionScene(guard.collision, np.eye(4), list(bodies), width=0.08)
    start = panda.fk(panda.home)
    corner, end = start.copy(), start.copy()
    corner[:3, 3] += (0.0, 0.0, RISE)
    end[:3, 3] += (0.0, ACROSS, RISE)
    end[:3, :3] = axis_angle((0.0, 0.0, 1.0), turn)[:3, :3] @ end[:3, :3]
    first = guard.line(scene, panda.home, start, corner, blend=RADIUS, speed=speed)
    then = guard.line(scene, first.trajectory.end, corner, end, speed=speed)
    return guard, scene, first, then, corner, end


def _tcp(panda: RobotModel, trajectory, times: np.ndarray) -> np.ndarray:
    return np.array([panda.fk(trajectory.sample(t)[0])[:3, 3] for t in times])


def _sampled(panda: RobotModel, trajectory, dt: float = 0.01):
    """The TCP along ``trajectory`` every ``dt``: times, positions, speeds, accelerations."""
    times = np.arange(0.0, trajectory.duration, dt)
    tcp = _tcp(panda, trajectory, times)
    velocity = np.diff(tcp, axis=0) / dt
    accel = np.linalg.norm(np.diff(velocity, axis=0), axis=1) / dt
    return times, tcp, np.linalg.norm(velocity, axis=1), accel


def test_a_rounded_corner_leaves_and_joins_its_lines_tangentially() -> None:
    start, corner, end = _at(0.5, 0.0, 0.2), _at(0.5, 0.0, 0.3), _at(0.5, 0.3, 0.3)
    rounded = round_corner(start, corner, end, RADIUS)
    assert rounded is not None
    points = rounded.poses[:, :3, 3]
    assert np.allclose(points[0], start[:3, 3]) and np.allclose(points[-1], end[:3, 3])
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    assert steps.max() <= CARTESIAN_STEP + 1e-9 and steps.min() >= 0.97 * steps.max()
    nearest = float(np.min(np.linalg.norm(points - corner[:3, 3], axis=1)))
    assert 0.001 < nearest < RADIUS
    heading = np.diff(points, axis=0) / steps[:, None]
    enters, leaves = int(rounded.enters), int(np.ceil(rounded.leaves))
    assert np.allclose(heading[:enters], (0, 0, 1), atol=1e-6)  # on the first line
    assert np.allclose(heading[leaves:], (0, 1, 0), atol=1e-6)  # on the second
    turns = np.arccos(np.clip(np.sum(heading[1:] * heading[:-1], axis=1), -1, 1))
    assert turns.max() < 0.2  # no kink: the curve turns a little at every step
    assert turns[: enters - 1].max() < 1e-6 and turns[leaves + 1 :].max() < 1e-6  # lines
    assert steps[0] / turns.max() > 0.01  # the tightest bend of the 30 mm blend, m


def test_corners_too_small_to_round_are_not() -> None:
    start, corner = _at(0.5, 0.0, 0.2), _at(0.5, 0.0, 0.3)
    assert round_corner(start, corner, _at(0.5, 0.003, 0.3), RADIUS) is None
    assert round_corner(corner, corner, _at(0.5, 0.3, 0.3), RADIUS) is None


def test_a_motion_taken_over_runs_on_through_the_corner_within_the_limits(
    panda: RobotModel,
) -> None:
    guard, scene, first, then, corner, end = _corner(panda)
    goal = guard.take_over(scene, first, 0.05, then)
    assert goal.follows is not None and goal.follows[0] == first.token
    leaves = goal.follows[1]
    assert 0.05 <= leaves < first.trajectory.duration
    trajectory = goal.trajectory
    before = np.arange(0.0, leaves, PERIOD)
    for t in before:  # the same motion up to where it takes over
        assert np.allclose(trajectory.sample(t)[0], first.trajectory.sample(t)[0], atol=1e-9)
    times, tcp, speed, accel = _sampled(panda, trajectory)
    assert speed.max() <= 0.5 * 1.02 and accel.max() <= 2.0 * 1.05
    corner_at = int(np.argmin(np.linalg.norm(tcp - corner[:3, 3], axis=1)))
    assert 0.001 < np.linalg.norm(tcp[corner_at] - corner[:3, 3]) < RADIUS
    assert speed[corner_at] > 0.15  # it passes the corner moving
    moving = speed[(times[1:] > 0.1) & (times[1:] < trajectory.duration - 0.1)]
    assert moving.min() > 0.1  # and never stops between
    assert np.allclose(panda.fk(trajectory.end)[:3, 3], end[:3, 3], atol=1e-5)
    stop_and_go = first.trajectory.duration + then.trajectory.duration
    assert trajectory.duration < stop_and_go - 0.05
    q = np.array([trajectory.sample(t)[0] for t in times])
    assert np.all(np.abs(np.diff(q, axis=0) / 0.01) <= panda.v_max * 1.01)
    assert goal.fallback is then.trajectory


def test_a_corner_into_a_transfer_that_turns_the_tool_is_rounded_too(panda: RobotModel) -> None:
    """Half speed (a carried tray) into a transfer that turns the tool 70°: the turn holds
    the second line's speed down, not the first's, so the arm arriving fast on the first
    still slows into the curve in time."""
    guard, scene, first, then, _, end = _corner(panda, turn=np.radians(70), speed=0.5)
    goal = guard.take_over(scene, first, 0.25, then)
    assert goal.follows[1] > 0  # rounded
    trajectory = goal.trajectory
    times = np.arange(0.0, trajectory.duration, 0.01)
    poses = [panda.fk(trajectory.sample(t)[0]) for t in times]
    tcp = np.array([p[:3, 3] for p in poses])
    speed = np.linalg.norm(np.diff(tcp, axis=0), axis=1) / 0.01
    assert speed.max() <= 0.25 * 1.02
    spin = [rotation_angle(a[:3, :3], b[:3, :3]) / 0.01 for a, b in itertools.pairwise(poses)]
    assert max(spin) <= 0.5 * 1.02  # half the 1 rad/s
    assert rotation_angle(panda.fk(trajectory.end)[:3, :3], end[:3, :3]) < 1e-3


def test_a_line_into_a_joint_motion_is_rounded_in_joint_space(panda: RobotModel) -> None:
    """A Move to a pose into a Move to a configuration (a task's way home): the corner is
    a curve of the joints, tangent to both motions' paths, within the limits."""
    guard, scene, first, _, corner, _ = _corner(panda)
    home = panda.home + np.array([0.4, 0.2, 0.0, 0.3, 0.0, -0.2, 0.0])
    then = guard.transfer_to_joints(scene, first.trajectory.end, home).goal
    assert then.trajectory.stops  # a joint motion
    goal = guard.take_over(scene, first, 0.05, then)
    assert goal.follows[1] > 0
    trajectory = goal.trajectory
    assert np.allclose(trajectory.end, home)
    times, tcp, speed, accel = _sampled(panda, trajectory)
    assert speed.max() <= 0.5 * 1.02 and accel.max() <= 2.0 * 1.05
    q = np.array([trajectory.sample(t)[0] for t in times])
    assert np.all(np.abs(np.diff(q, axis=0) / 0.01) <= panda.v_max * 1.01)
    near = np.linalg.norm(tcp - corner[:3, 3], axis=1)
    assert 0.0005 < near.min() < RADIUS
    assert speed[int(np.argmin(near))] > 0.1  # passed moving
    assert trajectory.duration < first.trajectory.duration + then.trajectory.duration - 0.02


def test_a_rounded_corner_that_would_touch_something_is_not_taken(panda: RobotModel) -> None:
    """A post by the hand's edge where the rounded path, and only it, would graze it: the
    next motion then starts from rest at the corner."""
    x, y, z = panda.fk(panda.home)[:3, 3]
    post = Body("post", Box((0.01, 0.01, 0.01)), _at(x + 0.03, y + 0.11, z + RISE + 0.03))
    guard, scene, first, then, _, _ = _corner(panda, [post])  # both lines are clear of it
    goal = guard.take_over(scene, first, 0.05, then)
    assert goal.follows == (first.token, -np.inf)
    assert goal.trajectory is then.trajectory
    clear = guard.take_over(
        MotionScene(guard.collision, np.eye(4), [], width=0.08), first, 0.05, then
    )
    assert clear.follows[1] > 0  # without the post the corner is rounded


class _Arm:
    """Joints that follow the shared controller's commands exactly (as the sim arm)."""

    def __init__(self, panda: RobotModel) -> None:
        self.q, self.dq = panda.home.copy(), np.zeros(panda.nq)
        self.controller = ArmController(panda, np.eye(4), LIMITS, lambda: (self.q, self.dq))
        self.panda = panda

    def run(self, seconds: float) -> list[float]:
        """TCP speeds over ``seconds`` of control periods."""
        speeds = []
        for _ in range(round(seconds / PERIOD)):
            before = self.panda.fk(self.q)[:3, 3]
            self.dq = self.controller.step(self.q, self.dq, PERIOD)
            self.q = self.q + self.dq * PERIOD
            speeds.append(float(np.linalg.norm(self.panda.fk(self.q)[:3, 3] - before)) / PERIOD)
        return speeds


def test_the_controller_takes_over_in_time_and_else_stops_at_the_corner(
    panda: RobotModel,
) -> None:
    guard, scene, first, then, _, end = _corner(panda)
    goal = guard.take_over(scene, first, 0.05, then)

    on_time = _Arm(panda)
    on_time.controller.set_goal(first)
    on_time.run(0.04)
    on_time.controller.set_goal(goal)
    assert on_time.controller.goal is goal
    speeds = on_time.run(goal.trajectory.duration - 0.04 + 0.05)
    assert min(speeds[20 : int((goal.trajectory.duration - 0.2) / PERIOD)]) > 0.1
    assert on_time.controller.progress().arrived

    late = _Arm(panda)
    late.controller.set_goal(first)
    late.run(0.3)  # past the instant the goal takes over at: end the first motion, then go
    late.controller.set_goal(goal)
    joined = late.controller.goal
    both = first.trajectory.profiles + then.trajectory.profiles
    assert all(a is b for a, b in zip(joined.trajectory.profiles, both, strict=True))
    speeds = late.run(first.trajectory.duration + then.trajectory.duration - 0.3 + 0.05)
    at_corner = int((first.trajectory.duration - 0.3) / PERIOD)
    assert min(speeds[at_corner - 10 : at_corner + 10]) < 0.005  # it stopped there
    assert late.controller.progress().arrived
    assert np.linalg.norm(panda.fk(late.q)[:3, 3] - end[:3, 3]) < 0.0005

    ended = _Arm(panda)
    ended.controller.set_goal(first)
    ended.run(first.trajectory.duration + 0.3)
    ended.controller.set_goal(goal)  # the followed motion is over: the fallback, from rest
    assert ended.controller.goal.trajectory is then.trajectory
    assert ended.controller.goal.follows is None


def test_a_pause_in_a_rounded_corner_resumes_along_the_path_that_was_checked(
    panda: RobotModel,
) -> None:
    guard, scene, first, then, corner, end = _corner(panda)
    goal = guard.take_over(scene, first, 0.05, then)
    trajectory = goal.trajectory
    leaves = goal.follows[1]
    times = np.arange(leaves, trajectory.duration, 0.002)
    tcp = _tcp(panda, trajectory, times)
    in_curve = times[int(np.argmin(np.linalg.norm(tcp - corner[:3, 3], axis=1)))]
    q_paused = trajectory.sample(in_curve)[0]
    resumed = guard.resume(goal, q_paused)
    assert resumed.follows is None and resumed.token == goal.token
    assert np.allclose(resumed.trajectory.sample(0.0)[0], q_paused)
    assert np.allclose(resumed.trajectory.end, trajectory.end)
    path = np.array([trajectory.sample(t)[0] for t in times])
    for t in np.arange(0.0, resumed.trajectory.duration, 0.01):  # on the checked path
        q = resumed.trajectory.sample(t)[0]
        assert np.min(np.max(np.abs(path - q), axis=1)) < 0.002
    tcp_end = panda.fk(resumed.trajectory.end)
    assert rotation_angle(tcp_end[:3, :3], end[:3, :3]) < 1e-3


def test_a_goal_keeps_its_token_through_a_pickle(panda: RobotModel) -> None:
    """A real arm's control law runs in another process: the goal it follows is named by
    the token the goal that takes over from it carries."""
    import pickle

    guard, scene, first, then, _, _ = _corner(panda)
    goal = guard.take_over(scene, first, 0.05, then)
    copied = pickle.loads(pickle.dumps(first))
    assert isinstance(copied, TrajectoryGoal) and copied.token == goal.follows[0]
    assert TrajectoryGoal(first.trajectory).token != first.token
