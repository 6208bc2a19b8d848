"""The cell conformance suite: what every backend must do, through the cell interface only.

Each test runs on every rig of :data:`tests.cell.rigs.RIGS` and touches the cell
only as ``cell.arm``, ``cell.gripper``, ``cell.camera``, ``cell.tactile``,
``cell.clock``, ``cell.table``, ``cell.safety`` and ``cell.robot``. Bounds come
from the cell's declared limits or from samples the test takes, never from a
backend's internals. A backend counts as done when it passes.

A real arm's measurements are never exactly still and its clock runs on its own, so
what "stays where it is" means is sampled at rest (:func:`stillness`: zero on a
simulated arm, which keeps every bound exact there), and every sample of a moving
arm is one consistent :meth:`~pbd.cell.interfaces.Arm.state`.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest

from pbd.cell.interfaces import (
    Arm,
    Camera,
    Cell,
    Clock,
    GoalRejected,
    Gripper,
    GripperStatus,
    JointGoal,
    PoseGoal,
    Tactile,
    TrajectoryGoal,
)
from pbd.control.reach import solve_ik
from pbd.geometry import Matrix, invert, rotation_angle
from pbd.motion.paths import through
from pbd.motion.planner import plan_transfer
from pbd.motion.robot_collision import robot_collision
from pbd.motion.scene import Body, MotionScene
from pbd.motion.shapes import Box
from pbd.motion.trajectory import time_parameterize

from .rigs import RIGS, Rig

MOVE_TIMEOUT_S = 15.0
"""Cell time allowed for any one move of the suite (the longest takes ~4 s)."""
GRIPPER_TIMEOUT_S = 3.0
"""Cell time allowed for the fingers to travel and the force to settle."""
STEADY_S = 0.02
"""A gripper whose fingers stood and whose force held for this long (cell time) has settled."""
FORCE_STEADY = 0.002
"""Largest force change, as a fraction of the gripper's force limit, that counts as held."""


# -- helpers ------------------------------------------------------------------------------
def wait_until(rig: Rig, done: Callable[[], bool], timeout: float) -> bool:
    """Let cell time pass one control period at a time until ``done()``; False on timeout."""
    clock = rig.cell.clock
    deadline = clock.now() + timeout
    while not done():
        if clock.now() > deadline:
            return False
        clock.wait(rig.control_period)
    return True


@dataclass(frozen=True)
class Stillness:
    """How much a resting arm's readings move: 0 on a simulated arm, noise on a real one."""

    q: float
    """Largest spread of one joint's position, rad."""
    dq: float
    """Largest joint speed read, rad/s."""
    camera: float
    """Largest spread of one entry of the camera's pose."""

    @property
    def q_apart(self) -> float:
        """How far two resting readings of a joint may lie apart: twice the sampled
        spread, since a finite sample's spread underestimates the noise's (on franky-sim
        a reading taken after the sample fell 0.2 % outside it). 0 on a simulated arm,
        and far below any commanded motion."""
        return 2.0 * self.q


def stillness(rig: Rig, seconds: float = 0.2) -> Stillness:
    """Sample the resting arm for ``seconds`` of cell time, one control period apart."""
    cell = rig.cell
    states, poses = [], []
    for _ in range(max(3, round(seconds / rig.control_period))):
        states.append(cell.arm.state())
        poses.append(cell.camera.pose())
        cell.clock.wait(rig.control_period)
    q = np.array([s.q for s in states])
    dq = np.array([s.dq for s in states])
    return Stillness(
        float(np.max(np.ptp(q, axis=0))),
        float(np.max(np.abs(dq))),
        float(np.max(np.ptp(np.array(poses), axis=0))),
    )


def state_tcp(rig: Rig, q: np.ndarray) -> np.ndarray:
    """world_T_tcp at the joints ``q`` of one state (the cell's own kinematics)."""
    return rig.cell.arm.world_T_base @ rig.cell.robot.fk(q)


def near(a: Matrix, b: Matrix, metres: float) -> bool:
    return float(np.linalg.norm(a[:3, 3] - b[:3, 3])) <= metres


def go(rig: Rig, target: Matrix) -> None:
    """Bring the TCP to ``target``, passing above the object on the way to or from it."""
    arm = rig.cell.arm
    path = []
    if near(arm.tcp_pose(), rig.grasp_tcp, 0.02) and not near(target, rig.grasp_tcp, 0.02):
        path.append(rig.approach_tcp)
    if near(target, rig.grasp_tcp, 0.02) and not near(arm.tcp_pose(), rig.grasp_tcp, 0.02):
        path.append(rig.approach_tcp)
    for pose in [*path, target]:
        here = arm.tcp_pose()
        if near(here, pose, 0.001) and rotation_angle(here[:3, :3], pose[:3, :3]) < 0.01:
            continue
        arm.set_goal(PoseGoal(pose))
        assert wait_until(rig, lambda: arm.progress().arrived, MOVE_TIMEOUT_S), arm.progress()


def settle_gripper(
    rig: Rig, record: Callable[[GripperStatus], None] | None = None
) -> GripperStatus:
    """Wait until the fingers have stopped and the force has not changed for
    ``STEADY_S``; ``record`` sees the status of every control period on the way."""
    gripper = rig.cell.gripper
    window = max(3, round(STEADY_S / rig.control_period))
    force_band = FORCE_STEADY * gripper.limits.max_force
    history: list[GripperStatus] = []

    def settled() -> bool:
        history.append(gripper.status())
        if record is not None:
            record(history[-1])
        recent = history[-window:]
        forces = [s.force_n for s in recent]
        return (
            len(recent) == window
            and not any(s.moving for s in recent)
            and max(forces) - min(forces) <= force_band
        )

    assert wait_until(rig, settled, GRIPPER_TIMEOUT_S), history[-1]
    return history[-1]


def open_fully(rig: Rig) -> GripperStatus:
    gripper = rig.cell.gripper
    gripper.move(gripper.limits.max_width, gripper.limits.max_speed)
    return settle_gripper(rig)


def squeeze_samples(rig: Rig, force: float) -> tuple[np.ndarray, np.ndarray]:
    """Close on the object with ``force``; (force N, pressure Pa) of every control period
    until the squeeze has settled."""
    cell = rig.cell
    samples: list[tuple[float, float]] = []
    cell.gripper.grasp(0.0, cell.gripper.limits.max_speed / 2, force)
    tactile = cell.tactile

    def record(s: GripperStatus) -> None:
        samples.append((s.force_n, 0.0 if tactile is None else tactile.pressure()))

    status = settle_gripper(rig, record)
    assert detected(rig, status)
    forces, pressures = np.array(samples).T
    return forces, pressures


def detected(rig: Rig, status: GripperStatus) -> bool:
    """Whether the fingers hold the object: the gripper says so, or (a gripper that
    declares no object detection) they stopped at its width."""
    if rig.cell.gripper.limits.object_detection:
        return status.object_detected
    return abs(status.width_m - rig.object_width) <= 1e-3 + rig.gripper_accuracy


def needs_force_control(rig: Rig) -> None:
    if not rig.cell.gripper.limits.force_control:
        pytest.skip("this gripper squeezes with a fixed force")


@pytest.fixture
def rig(backend_rig: Rig) -> Rig:
    """The backend's cell with the arm at rest, the fingers open and no tactile watch."""
    cell = backend_rig.cell
    if cell.tactile is not None:
        cell.tactile.watch(None)
    cell.arm.hold()
    assert wait_until(backend_rig, cell.arm.at_rest, 3.0)
    assert not open_fully(backend_rig).object_detected
    return backend_rig


# -- the interface itself ------------------------------------------------------------------
def test_the_cell_implements_the_interface(rig: Rig) -> None:
    cell = rig.cell
    assert isinstance(cell, Cell)
    assert isinstance(cell.arm, Arm)
    assert isinstance(cell.gripper, Gripper)
    assert isinstance(cell.camera, Camera)
    assert isinstance(cell.clock, Clock)
    assert cell.tactile is None or isinstance(cell.tactile, Tactile)
    assert cell.robot is cell.arm.model
    for pose in (rig.grasp_tcp, rig.approach_tcp, rig.free_tcp, rig.target_tcp):
        assert cell.safety.contains(pose[:3, 3])
        assert cell.table.contains_xy(pose[:3, 3])
    assert not near(rig.free_tcp, rig.target_tcp, 0.3)
    assert 0.0 < rig.squeeze_force <= 0.5 * cell.gripper.limits.max_force
    assert 0.0 < rig.object_width < cell.gripper.limits.max_width


# -- the arm ---------------------------------------------------------------------------------
def test_pose_goal_arrives_within_its_tolerance_and_settles(rig: Rig) -> None:
    arm = rig.cell.arm
    go(rig, rig.free_tcp)
    goal = PoseGoal(rig.target_tcp, position_tolerance=0.0005, orientation_tolerance=0.005)
    arm.set_goal(goal)
    assert arm.goal is goal
    assert not arm.progress().arrived
    assert wait_until(rig, lambda: arm.progress().arrived, MOVE_TIMEOUT_S), arm.progress()
    for _ in range(int(0.3 / rig.control_period)):  # it stays there
        pose = arm.tcp_pose()
        assert np.linalg.norm(pose[:3, 3] - goal.target[:3, 3]) <= goal.position_tolerance
        assert rotation_angle(pose[:3, :3], goal.target[:3, :3]) <= goal.orientation_tolerance
        assert arm.progress().arrived
        rig.cell.clock.wait(rig.control_period)
    assert np.max(np.abs(arm.state().dq)) < 0.02


def test_joint_goal_arrives(rig: Rig) -> None:
    arm = rig.cell.arm
    go(rig, rig.target_tcp)
    goal = JointGoal(rig.home_q, tolerance=0.002)
    assert np.max(np.abs(arm.state().q - goal.q)) > 0.2  # a real move
    arm.set_goal(goal)
    assert wait_until(rig, lambda: arm.progress().arrived, MOVE_TIMEOUT_S), arm.progress()
    rig.cell.clock.wait(0.2)
    assert np.max(np.abs(arm.state().q - goal.q)) <= goal.tolerance
    assert arm.progress().arrived
    # the TCP is where the measured joints put it (a real arm holds within the tolerance,
    # not on the goal itself; its readings move between two reads)
    before = state_tcp(rig, arm.state().q)
    pose = arm.tcp_pose()
    after = state_tcp(rig, arm.state().q)
    assert np.allclose(pose, before, atol=1e-6 + float(np.max(np.abs(after - before))))


POST = 0.06
"""Edge of the cube set in the way of the straight joint motion, m."""


def _table(rig: Rig) -> Body:
    t = rig.cell.table
    slab = np.eye(4)
    slab[:3, 3] = (t.center_x, t.center_y, -0.5)
    return Body("table", Box((t.size_x, t.size_y, 1.0)), slab, "table")


def _scene_with_a_post(rig: Rig, q_start: np.ndarray, q_goal: np.ndarray) -> MotionScene:
    """The table, and a cube where the TCP passes halfway along the straight joint motion
    (left out if it would touch the arm at either end)."""
    cell = rig.cell
    collision = robot_collision(cell.robot)
    middle = state_tcp(rig, 0.5 * (q_start + q_goal))
    post = Body("post", Box((POST, POST, POST)), middle)
    scene = MotionScene(collision, cell.arm.world_T_base, [_table(rig), post])
    if scene.contact(q_start) is None and scene.contact(q_goal) is None:
        return scene
    return MotionScene(collision, cell.arm.world_T_base, [_table(rig)])


def test_a_planned_trajectory_arrives_and_its_recorded_joints_are_clear(rig: Rig) -> None:
    cell, arm = rig.cell, rig.cell.arm
    if cell.robot.urdf is None:
        pytest.skip("the backend's robot has no URDF, so no collision model")
    go(rig, rig.free_tcp)
    q_start = arm.state().q
    ik = solve_ik(cell.robot, invert(arm.world_T_base) @ rig.target_tcp, q_start)
    assert ik.success
    scene = _scene_with_a_post(rig, q_start, ik.q)
    plan = plan_transfer(scene, q_start, ik.q)
    trajectory = time_parameterize(cell.robot, plan.waypoints, tcp_limits=cell.safety)
    goal = TrajectoryGoal(trajectory)
    recorded = [q_start]
    arm.set_goal(goal)
    assert arm.goal is goal

    def arrived() -> bool:
        recorded.append(arm.state().q)
        return arm.progress().arrived

    assert wait_until(rig, arrived, trajectory.duration + MOVE_TIMEOUT_S), arm.progress()
    assert near(
        state_tcp(rig, arm.state().q), state_tcp(rig, trajectory.end), goal.position_tolerance
    )
    assert near(arm.tcp_pose(), rig.target_tcp, 0.002)
    assert scene.first_contact(through(recorded)) is None


def test_a_trajectory_taking_over_passes_the_corner_without_stopping(rig: Rig) -> None:
    """A straight TCP line up, taken over before the arm slows by a line across (a Grasp's
    retreat into a Place's transfer): the arm passes the corner moving, on the clock of
    the motion it took over from, and arrives where the second line ends."""
    from pbd.bt.motion_guard import MotionGuard

    cell, arm = rig.cell, rig.cell.arm
    if cell.robot.urdf is None:
        pytest.skip("the backend's robot has no URDF, so no collision model")
    go(rig, rig.free_tcp)
    q_start = arm.state().q
    collision = robot_collision(cell.robot)
    scene = MotionScene(collision, arm.world_T_base, [_table(rig)])
    guard = MotionGuard(cell.robot, arm.world_T_base, collision, [], {}, cell.safety)
    start = state_tcp(rig, q_start)
    corner, end = start.copy(), start.copy()
    corner[2, 3] += 0.06
    end[:3, 3] += (0.0, 0.12, 0.06)
    first = guard.line(scene, q_start, start, corner, blend=0.02)
    then = guard.line(scene, first.trajectory.end, corner, end)
    arm.set_goal(first)
    cell.clock.wait(rig.control_period)
    goal = guard.take_over(scene, first, arm.progress().elapsed + 0.1, then)
    assert goal.follows is not None and goal.follows[1] > 0  # the corner was rounded
    arm.set_goal(goal)
    states = [arm.state()]

    def arrived() -> bool:
        states.append(arm.state())
        return arm.progress().arrived

    assert wait_until(rig, arrived, goal.trajectory.duration + MOVE_TIMEOUT_S), arm.progress()
    assert near(state_tcp(rig, arm.state().q), end, 0.001)
    times = np.array([s.time for s in states])
    tcp = np.array([state_tcp(rig, s.q)[:3, 3] for s in states])
    nearest = int(np.argmin(np.linalg.norm(tcp - corner[:3, 3], axis=1)))
    assert 0.0005 < np.linalg.norm(tcp[nearest] - corner[:3, 3]) < 0.02
    around = slice(max(nearest - 5, 0), nearest + 6)  # a few control periods either side
    travelled = np.linalg.norm(tcp[around][-1] - tcp[around][0])
    assert travelled / (times[around][-1] - times[around][0]) > 0.05  # moving, not stopped


def test_hold_while_moving_decelerates_within_the_joint_limits_and_comes_to_rest(rig: Rig) -> None:
    cell = rig.cell
    arm, a_max = cell.arm, cell.robot.a_max
    go(rig, rig.free_tcp)
    still = stillness(rig)
    arm.set_goal(PoseGoal(rig.target_tcp))
    cell.clock.wait(0.5)
    before = arm.state()
    assert np.max(np.abs(before.dq)) > 0.1, "the arm should be moving fast before the stop"

    arm.hold()
    assert arm.goal is None
    states = [before]

    def sample_until_rest() -> bool:
        states.append(arm.state())
        return arm.at_rest()

    stop_time = float(np.max(np.abs(before.dq) / a_max))
    assert wait_until(rig, sample_until_rest, stop_time + rig.settle)
    noise = 2.0 * still.dq  # two readings, each off by up to the resting arm's
    for prev, cur in itertools.pairwise(states):
        dt = cur.time - prev.time
        assert np.all(np.abs(cur.dq - prev.dq) <= a_max * dt * (1 + 1e-6) + 1e-9 + noise), (
            f"deceleration beyond the joint limits at t={cur.time:.3f} s"
        )
    rest = arm.state()
    assert arm.at_rest()  # the cell's own rest: exactly zero on a simulated arm
    cell.clock.wait(0.2)
    # it holds where it came to rest
    assert np.allclose(arm.state().q, rest.q, atol=1e-9 + still.q_apart)
    assert arm.progress().arrived


@pytest.mark.parametrize("where", ["beyond x max", "below the table", "beyond y min"])
def test_pose_goal_outside_the_workspace_is_rejected_and_the_arm_stays(
    rig: Rig, where: str
) -> None:
    cell = rig.cell
    arm, safety = cell.arm, cell.safety
    go(rig, rig.free_tcp)
    arm.hold()
    assert wait_until(rig, arm.at_rest, 3.0)
    still = stillness(rig)
    q = arm.state().q
    target = rig.free_tcp.copy()
    if where == "beyond x max":
        target[0, 3] = safety.workspace_max[0] + 0.05
    elif where == "below the table":
        target[2, 3] = safety.workspace_min[2] - 0.05
    else:
        target[1, 3] = safety.workspace_min[1] - 0.05

    with pytest.raises(GoalRejected, match="workspace"):
        arm.set_goal(PoseGoal(target))
    assert arm.goal is None
    cell.clock.wait(0.2)
    assert np.max(np.abs(arm.state().q - q)) <= still.q_apart
    assert arm.at_rest()


def tcp_speeds_of_move(rig: Rig, goal: PoseGoal | JointGoal) -> np.ndarray:
    """Follow ``goal`` to arrival from the free pose; the TCP speed of every control period."""
    arm = rig.cell.arm
    go(rig, rig.free_tcp)
    arm.set_goal(goal)
    speeds = []
    state = arm.state()
    last = (state.time, state_tcp(rig, state.q)[:3, 3])

    def sample() -> bool:
        nonlocal last
        state = arm.state()  # one reading: a real arm's clock moves between two
        now = (state.time, state_tcp(rig, state.q)[:3, 3])
        if now[0] > last[0]:
            speeds.append(float(np.linalg.norm(now[1] - last[1])) / (now[0] - last[0]))
        last = now
        return arm.progress().arrived

    assert wait_until(rig, sample, MOVE_TIMEOUT_S), arm.progress()
    return np.array(speeds)


@pytest.mark.parametrize("kind", ["pose", "joint"])
def test_tcp_speed_never_exceeds_the_safety_limit(rig: Rig, kind: str) -> None:
    limit = rig.cell.safety.max_linear_speed
    # a goal asking for far more than the limit: the safety filter must hold it
    fast = (
        PoseGoal(rig.target_tcp, speed=10.0)
        if kind == "pose"
        else JointGoal(rig.home_q, speed=10.0)
    )
    speeds = tcp_speeds_of_move(rig, fast)
    assert speeds.max() <= limit * 1.01, f"TCP at {speeds.max():.3f} m/s, limit {limit} m/s"
    assert speeds.max() > 0.3 * limit  # the move was fast enough to test the limit


@pytest.mark.parametrize("kind", ["pose", "joint"])
def test_goal_speed_is_a_fraction_of_the_maximum_tcp_speed(rig: Rig, kind: str) -> None:
    """The task language's Move ``speed``: a fraction of the maximum TCP speed."""
    fraction, limit = 0.25, rig.cell.safety.max_linear_speed
    slow = (
        PoseGoal(rig.target_tcp, speed=fraction)
        if kind == "pose"
        else JointGoal(rig.home_q, speed=fraction)
    )
    speeds = tcp_speeds_of_move(rig, slow)
    assert speeds.max() <= fraction * limit * 1.01, (
        f"TCP at {speeds.max():.3f} m/s at speed {fraction}, limit {limit} m/s"
    )


# -- the gripper -----------------------------------------------------------------------------
def test_gripper_opens_to_a_width(rig: Rig) -> None:
    gripper = rig.cell.gripper
    go(rig, rig.free_tcp)
    for width in (0.5 * gripper.limits.max_width, gripper.limits.max_width):
        gripper.move(width, gripper.limits.max_speed)
        assert gripper.status().moving
        status = settle_gripper(rig)
        assert abs(status.width_m - width) <= 5e-4 + rig.gripper_accuracy
        assert not status.moving
        assert not status.object_detected
        assert status.fault is None


def test_gripper_closes_on_the_object(rig: Rig) -> None:
    gripper = rig.cell.gripper
    go(rig, rig.grasp_tcp)
    force = rig.squeeze_force
    gripper.grasp(0.0, gripper.limits.max_speed / 2, force)
    status = settle_gripper(rig)
    assert detected(rig, status)
    assert abs(status.width_m - rig.object_width) <= 1e-3 + rig.gripper_accuracy
    assert 0.0 < status.force_n <= force + 1e-6
    assert status.force_n <= gripper.limits.max_force + 1e-6
    assert not status.moving
    status = open_fully(rig)
    assert not status.object_detected
    assert status.force_n <= FORCE_STEADY * gripper.limits.max_force


def test_gripper_without_a_watch_squeezes_with_the_commanded_force(rig: Rig) -> None:
    needs_force_control(rig)
    go(rig, rig.grasp_tcp)
    forces, pressures = squeeze_samples(rig, rig.squeeze_force)
    assert forces[-1] == pytest.approx(rig.squeeze_force, rel=0.02)
    if rig.cell.tactile is not None:  # the sensor feels the squeeze
        assert pressures[-1] > pressures[0] + 1000.0


def test_gripper_closes_fully_on_nothing(rig: Rig) -> None:
    gripper = rig.cell.gripper
    go(rig, rig.free_tcp)
    gripper.grasp(0.0, gripper.limits.max_speed, rig.squeeze_force)
    status = settle_gripper(rig)
    assert not status.object_detected
    assert status.width_m <= 1e-3 + rig.gripper_accuracy
    assert not status.moving


def test_gripper_force_is_limited(rig: Rig) -> None:
    needs_force_control(rig)
    gripper = rig.cell.gripper
    go(rig, rig.grasp_tcp)
    max_force = gripper.limits.max_force
    gripper.grasp(0.0, gripper.limits.max_speed / 2, 2.0 * max_force)
    status = settle_gripper(rig)
    assert detected(rig, status)
    assert 0.8 * max_force <= status.force_n <= max_force + 1e-6


# -- tactile ---------------------------------------------------------------------------------
def test_tactile_watch_stops_the_squeeze_within_one_sensor_period(rig: Rig) -> None:
    tactile = rig.cell.tactile
    if tactile is None:
        pytest.skip("this cell has no tactile sensor")
    go(rig, rig.grasp_tcp)
    # unwatched: the sensor's Pa per N and noise at a steady force, one period of the ramp
    forces, _ = squeeze_samples(rig, rig.squeeze_force)
    held = []
    for _ in range(int(0.2 / rig.control_period)):
        rig.cell.clock.wait(rig.control_period)
        held.append(tactile.pressure())
    full_pressure = float(np.median(held))
    pa_per_n = full_pressure / forces[-1]
    noise = 5.0 * float(np.std(held)) + 1e-6 * full_pressure
    one_step_ramp = pa_per_n * float(np.max(np.diff(forces)))
    open_fully(rig)

    limit = 0.5 * full_pressure
    tactile.watch(limit)
    assert tactile.limit == limit
    forces, pressures = squeeze_samples(rig, rig.squeeze_force)
    tactile.watch(None)

    over = np.flatnonzero(pressures > limit)
    assert over.size, "the watch limit was never reached (the test would be vacuous)"
    first = int(over[0])
    assert forces[first:].max() <= forces[first] + float(np.max(np.diff(forces[: first + 1])))
    assert pressures.max() <= limit + one_step_ramp + noise
    assert forces[-1] < 0.75 * rig.squeeze_force  # the squeeze stopped short of the command
    assert detected(rig, rig.cell.gripper.status())


# -- the camera ------------------------------------------------------------------------------
def test_camera_frame_has_the_model_size_the_clock_stamp_and_the_camera_pose(rig: Rig) -> None:
    """A frame is fresh (taken between the call and the return, stamped on the cell's
    clock: a real camera's stamp is its exposure's, not the return's) and posed where
    the arm held the camera; the arm stands still, so that pose is the camera's now."""
    cell = rig.cell
    camera = cell.camera
    go(rig, rig.free_tcp)
    cell.arm.hold()
    assert wait_until(rig, cell.arm.at_rest, 3.0)
    still = stillness(rig)
    for _ in range(2):
        before = camera.pose()
        called = cell.clock.now()
        frame = camera.capture()
        assert frame.image.shape[:2] == (camera.model.height, camera.model.width)
        assert called <= frame.stamp <= cell.clock.now()
        after = camera.pose()
        drift = float(np.max(np.abs(after - before)))  # the resting arm, while it rendered
        assert np.allclose(frame.world_T_camera, before, atol=1e-9 + drift + still.camera)
        mount = camera.mount
        assert np.allclose(
            camera.pose(),
            cell.arm.frame_pose(mount.frame) @ mount.frame_T_camera,
            atol=1e-9 + still.camera,
        )
        assert len(np.unique(frame.image)) > 1  # something is in view: the table, at least
        cell.clock.wait(0.1)


# -- the clock -------------------------------------------------------------------------------
@pytest.mark.parametrize("dt", [0.002, 0.01, 0.0333, 0.1, 0.5])
def test_clock_wait_advances_now_by_dt_and_time_never_goes_backwards(rig: Rig, dt: float) -> None:
    clock, arm = rig.cell.clock, rig.cell.arm
    stamps = [clock.now()]
    for _ in range(3):
        start = clock.now()
        clock.wait(dt)
        assert abs(clock.now() - start - dt) <= rig.wait_resolution + 1e-9
        stamps += [arm.state().time, clock.now()]
    assert all(b >= a for a, b in itertools.pairwise(stamps))
    before = clock.now()
    assert before <= arm.state().time <= clock.now()  # the state is stamped on this clock


# -- closing ---------------------------------------------------------------------------------
@pytest.mark.parametrize("backend", sorted(RIGS))
def test_close_is_idempotent(backend: str) -> None:
    rig = RIGS[backend]()
    try:
        rig.cell.close()
        rig.cell.close()
    finally:
        rig.stop()  # the rig's peer process (franky-sim, the ros2 peer) outlives the cell
