"""Every motion at run time, checked before it starts and sent as a trajectory.

A transfer (to a pre-grasp, a pre-place, a Move's pose, a viewpoint) goes the TCP's
straight line where the arm can follow it clear of everything, else a joint motion to
the IK's solution (the same IK validate proves poses with, seeded at the arm's
configuration now), planned around what blocks it; an approach or a retreat follows
its straight line. Each is checked in the motion scene at the poses the scene memory
holds and sent as the trajectory of the joints that were checked. A motion that cannot
be made fails its step before the arm moves, naming why: the pose is out of reach (how
far the IK misses), the goal configuration touches something, or no path was found.

    guard = MotionGuard.from_cell(cell_file, cell_dir, objects, cell.robot)  # once a run
    scene = guard.scene_from(memory.instances(), q_now, tcp_now, width=w)    # per motion
    arm.set_goal(guard.transfer(scene, q_now, world_T_target).goal)          # a transfer
    arm.set_goal(guard.line(scene, q_now, tcp_now, world_T_goal))            # a line
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from pbd import geometry
from pbd.bt.clearance_guard import table_seen_at
from pbd.cell.cell_file import (
    gripper_tool,
    held_body,
    object_body,
    safety_limits,
    static_bodies,
)
from pbd.cell.interfaces import TrajectoryGoal
from pbd.control.reach import solve_ik
from pbd.control.robot import RobotModel
from pbd.control.safety import SafetyLimits
from pbd.dsl.cell import CellFile
from pbd.dsl.objects import ObjectType
from pbd.geometry import Matrix
from pbd.motion.blend import round_corner, round_joint_corner
from pbd.motion.paths import RESOLUTION, CartesianPath, cartesian_line, cartesian_path, through
from pbd.motion.planner import NoPath, Plan, plan_transfer
from pbd.motion.robot_collision import RobotCollision, robot_collision
from pbd.motion.scene import Body, MotionScene
from pbd.motion.trajectory import JointTrajectory, Profile, taking_over, time_parameterize
from pbd.perception.scene_memory import ObjectEstimate

ARRIVAL = (0.0005, 0.005)
"""Within (m, rad) of its end's TCP pose a motion counts as arrived, unless a step asks
for another (a Move's ``tolerance``): a pose goal's default."""
HEADING_TOLERANCE = 0.05
"""The arm must be heading this near (rad) straight at a motion's end for the next motion
to round the corner there (it is on that motion's line, not in a curve of its own)."""


def seen_table(static: list[Body], estimates: list[ObjectEstimate]) -> list[Body]:
    """The static bodies with the table's top where the objects standing on it are seen
    (:func:`~pbd.bt.clearance_guard.table_seen_at`)."""
    low = table_seen_at(estimates)
    if low == 0.0:
        return list(static)
    lowered = np.eye(4)
    lowered[2, 3] = low
    return [
        Body(b.name, b.shape, lowered @ b.pose, b.kind) if b.kind == "table" else b for b in static
    ]


class TransferRefused(Exception):
    """A transfer the arm must not start; the message says why."""


@dataclass(frozen=True)
class Transfer:
    """A checked transfer: the goal to send, and what was planned."""

    goal: TrajectoryGoal
    plan: Plan


@dataclass
class MotionGuard:
    """What every transfer of a run shares: the robot's collision model and the cell's
    static bodies."""

    robot: RobotModel
    world_T_base: Matrix
    collision: RobotCollision
    static: list[Body]
    objects: Mapping[str, ObjectType]
    tcp_limits: SafetyLimits
    carry_speed: float = 1.0
    """The fraction of the limits a held object is moved at (the cell's ``gripper.carry_speed``:
    what the grip holds without slipping)."""

    @staticmethod
    def from_cell(
        cell: CellFile, cell_dir: Path, objects: Mapping[str, ObjectType], robot: RobotModel
    ) -> MotionGuard:
        return MotionGuard(
            robot,
            cell.robot.base.matrix(),
            robot_collision(robot, gripper_tool(cell)),
            static_bodies(cell, cell_dir),
            objects,
            safety_limits(cell),
            cell.gripper.carry_speed,
        )

    def scene(
        self,
        estimates: Iterable[ObjectEstimate],
        world_T_tcp: Matrix,
        *,
        width: float,
        grasping: str | None = None,
        support: str | None = None,
    ) -> MotionScene:
        """The motion scene at the memory's poses: the held object in the hand where the
        memory has it, every other object neither lost nor held as a body, and the table
        where the objects standing on it are seen (:func:`seen_table`)."""
        estimates = list(estimates)
        bodies, held = seen_table(self.static, estimates), None
        for e in estimates:
            otype = self.objects.get(e.object_type)
            if otype is None or e.lost:
                continue
            d = otype.dimensions
            size = (d.x, d.y, d.z)
            if e.held:
                held = held_body(e.instance_id, size, e.tcp_T_object(world_T_tcp))
            else:
                bodies.append(object_body(e.instance_id, size, e.pose))
        return MotionScene(
            self.collision,
            self.world_T_base,
            bodies,
            width=width,
            held=held,
            grasping=grasping,
            support=support,
        )

    def scene_from(
        self,
        estimates: Iterable[ObjectEstimate],
        q_now: np.ndarray,
        world_T_tcp: Matrix,
        *,
        width: float,
        grasping: str | None = None,
        support: str | None = None,
    ) -> MotionScene:
        """The motion scene for a motion starting at ``q_now``: as :meth:`scene`, and a
        held object resting where it is now (just grasped, its pose an estimate a few
        millimetres into its support) may leave what it rests on."""
        estimates = list(estimates)
        scene = self.scene(estimates, world_T_tcp, width=width, grasping=grasping, support=support)
        if scene.held is None or support is not None:
            return scene
        resting = scene.held_contact(q_now)
        if resting is None:
            return scene
        return self.scene(estimates, world_T_tcp, width=width, grasping=grasping, support=resting)

    def _speed(self, scene: MotionScene, speed: float) -> float:
        return min(speed, self.carry_speed) if scene.held is not None else speed

    def transfer(
        self,
        scene: MotionScene,
        q_now: np.ndarray,
        world_T_target: Matrix,
        *,
        speed: float = 1.0,
        tolerance: tuple[float, float] = ARRIVAL,
        blend: float = 0.0,
    ) -> Transfer:
        """The trajectory from ``q_now`` to the TCP at ``world_T_target``, proven clear: the
        TCP's straight line where the arm can follow it clear of everything (the way a
        taught motion goes, a carried object kept as it was held), else a joint motion to
        the IK's solution, planned where the straight joint motion is blocked;
        :class:`TransferRefused` naming why when none can be made. ``tolerance``: (m, rad)
        within which the arm counts as arrived (a Move's own; the IK solves tighter).
        ``blend``: how far before the end the next motion may take over (a straight line's)."""
        start = self.world_T_base @ self.robot.fk(q_now)
        try:  # the TCP's straight line first: what is carried stays level, as it was taught
            goal = self.line(
                scene, q_now, start, world_T_target, speed=speed, tolerance=tolerance, blend=blend
            )
        except TransferRefused:
            pass
        else:
            return Transfer(goal, Plan([q_now, goal.trajectory.end], planned=False))
        base_T_target = geometry.invert(self.world_T_base) @ world_T_target
        ik = solve_ik(
            self.robot,
            base_T_target,
            q_now,
            position_tolerance=min(1e-4, tolerance[0] / 4),
            rotation_tolerance=min(1e-3, tolerance[1] / 4),
        )
        if not ik.success:
            raise TransferRefused(
                f"the pose is not reachable within the joint limits (the IK misses it by "
                f"{ik.position_error * 1000:.1f} mm, {np.degrees(ik.rotation_error):.1f} deg)"
            )
        return self.transfer_to_joints(
            scene, q_now, ik.q, speed=speed, tolerance=tolerance, blend=blend
        )

    def line(
        self,
        scene: MotionScene,
        q_now: np.ndarray,
        world_T_start: Matrix,
        world_T_goal: Matrix,
        *,
        speed: float = 1.0,
        landing: tuple[float, float] | None = None,
        tolerance: tuple[float, float] = ARRIVAL,
        blend: float = 0.0,
    ) -> TrajectoryGoal:
        """The trajectory along the straight TCP line from ``world_T_start`` (where the arm
        is, at ``q_now``) to ``world_T_goal``, once the whole arm is proven clear along it:
        what is sent is the joint path that was checked. ``landing`` = (metres, speed):
        the line's last metres at that fraction of its speed (before a contact); ``blend``:
        how far before its end (m) the next motion may take over without a stop."""
        path = self.line_path(scene, q_now, world_T_start, world_T_goal)
        share = None
        if landing is not None:
            travel = float(np.linalg.norm(world_T_goal[:3, 3] - world_T_start[:3, 3]))
            share = (min(landing[0] / travel, 1.0) if travel > 0 else 0.0, landing[1])
        trajectory = time_parameterize(
            self.robot,
            path.waypoints,
            speed=self._speed(scene, speed),
            tcp_limits=self.tcp_limits,
            stops=False,
            landing=share,
        )
        return TrajectoryGoal(trajectory, *tolerance, blend=blend)

    def line_path(
        self, scene: MotionScene, q_now: np.ndarray, world_T_start: Matrix, world_T_goal: Matrix
    ) -> CartesianPath:
        """The joints of the straight TCP line, proven clear; :class:`TransferRefused`."""
        base_T_world = geometry.invert(self.world_T_base)
        path = cartesian_line(
            self.robot, base_T_world @ world_T_start, base_T_world @ world_T_goal, q_now
        )
        if not path.reached:
            raise TransferRefused(
                f"the straight line leaves the arm's reach (the IK misses it by "
                f"{path.miss_m * 1000:.1f} mm, {np.degrees(path.miss_rad):.1f} deg)"
            )
        hit = scene.first_contact(path.q)
        if hit is not None:
            fraction = hit[0] / max(len(path.q) - 1, 1)
            raise TransferRefused(f"{hit[1].describe()} ({fraction:.0%} of the way)")
        return path

    def take_over(
        self, scene: MotionScene, passing: TrajectoryGoal, at: float, then: TrajectoryGoal
    ) -> TrajectoryGoal:
        """``then`` (planned from ``passing``'s end, at rest there) as a goal that takes over
        from ``passing`` at ``at`` seconds on its clock without stopping: through the corner
        rounded within ``passing.blend`` where both are straight TCP lines and the rounded
        path is clear in ``scene``; else ``then`` run from rest at ``passing``'s end."""
        rounded = self._rounded(scene, passing, at, then) if passing.blend > 0 else None
        leaves, trajectory = (-math.inf, then.trajectory) if rounded is None else rounded
        return replace(
            then, trajectory=trajectory, follows=(passing.token, leaves), fallback=then.trajectory
        )

    def _rounded(
        self, scene: MotionScene, passing: TrajectoryGoal, at: float, then: TrajectoryGoal
    ) -> tuple[float, JointTrajectory] | None:
        """(the instant it leaves ``passing``, the trajectory) through the rounded corner:
        between two straight TCP lines a curve of the TCP, else one of the joints."""
        followed = passing.trajectory
        k, _ = followed.locate(at)
        t_c, q_c = followed.instant(at)
        if k < len(followed.profiles) - 1 or t_c >= followed.duration:
            return None  # on a planned path's earlier segment: it stops at its corners
        if followed.stops or then.trajectory.stops:
            rounded = self._joint_corner(followed, t_c, q_c, then.trajectory, passing.blend)
        else:
            rounded = self._tcp_corner(followed, t_c, q_c, then.trajectory, passing.blend)
        if rounded is None:
            return None
        points, curve = rounded
        if scene.first_contact(through(points)) is not None:
            return None
        trajectory = taking_over(
            self.robot,
            followed,
            t_c,
            list(points),
            curve,
            speed=then.trajectory.speed,
            tcp_limits=self.tcp_limits,
            then=then.trajectory.profiles[1:],
        )
        return None if trajectory is None else (t_c, trajectory)

    def _tcp_corner(
        self,
        followed: JointTrajectory,
        t_c: float,
        q_c: np.ndarray,
        then: JointTrajectory,
        blend: float,
    ) -> tuple[np.ndarray, tuple[float, float]] | None:
        """The joints through the rounded corner of two straight TCP lines, solved from
        ``q_c`` (on the first line, heading for its end)."""
        corner, end = self.robot.fk(followed.end), self.robot.fk(then.end)
        start = self.robot.fk(q_c)
        heading = (self.robot.jacobian(q_c) @ followed.sample(t_c)[1])[:3]
        toward = corner[:3, 3] - start[:3, 3]
        norms = float(np.linalg.norm(heading)) * float(np.linalg.norm(toward))
        if norms < 1e-12 or heading @ toward < math.cos(HEADING_TOLERANCE) * norms:
            return None
        curve = round_corner(start, corner, end, blend)
        if curve is None:
            return None
        path = cartesian_path(self.robot, curve.poses[1:], q_c)
        if not path.reached:
            return None
        return np.array(path.waypoints), (curve.enters, curve.leaves)

    def _joint_corner(
        self,
        followed: JointTrajectory,
        t_c: float,
        q_c: np.ndarray,
        then: JointTrajectory,
        blend: float,
    ) -> tuple[np.ndarray, tuple[float, float]] | None:
        """The joints through the rounded corner between the rest of the followed motion's
        last profile from ``q_c`` and the next motion's first, in joint space."""
        last = followed.profiles[-1]
        s_c, s_end = last.state(t_c - (followed.duration - last.duration))[0], float(last.s[-1])
        ahead = [q_c, *last.path()[math.floor(s_c) + 1 :]]
        travel = sum(float(np.max(np.abs(b - a))) for a, b in itertools.pairwise(ahead))
        n = max(2, math.ceil(travel / RESOLUTION))  # evenly along it, as the profile ran
        before = np.array([last.at(s)[0] for s in np.linspace(s_c, s_end, n + 1)])
        after = through(then.profiles[0].path())
        rounded = round_joint_corner(before, after, lambda q: self.robot.fk(q)[:3, 3], blend)
        if rounded is None:
            return None
        points, enters, leaves = rounded
        return points, (float(enters), float(leaves))

    def resume(self, goal: TrajectoryGoal, q_now: np.ndarray) -> TrajectoryGoal:
        """What is left of ``goal``'s motion from ``q_now``, timed again from rest (a
        paused trajectory resumed from its start would drive the arm back to where it
        began): along the rest of the path it was checked on, from its point nearest
        the arm (a hold stops the arm on the path's tangent, within its deceleration);
        each of its profiles still ahead as its own (a motion that took over from another
        without stopping: both paths as checked, at rest between them)."""
        trajectory = goal.trajectory
        runs, share = trajectory.remaining(q_now)
        landing = trajectory.landing
        if landing is not None:  # the same slowed stretch, a larger share of less path
            landing = (min(landing[0] / max(share, 1e-9), 1.0), landing[1])
        profiles: list[Profile] = []
        last_landing = None
        for k, run in enumerate(runs):
            timed = time_parameterize(
                self.robot,
                run,
                speed=trajectory.speed,
                tcp_limits=self.tcp_limits,
                stops=trajectory.stops,
                landing=landing if k == len(runs) - 1 else None,
            )
            profiles.extend(timed.profiles)
            last_landing = timed.landing
        resumed = JointTrajectory(tuple(profiles), trajectory.speed, trajectory.stops, last_landing)
        return replace(goal, trajectory=resumed, follows=None, fallback=None)

    def transfer_to_joints(
        self,
        scene: MotionScene,
        q_now: np.ndarray,
        q_goal: np.ndarray,
        *,
        speed: float = 1.0,
        tolerance: tuple[float, float] = ARRIVAL,
        blend: float = 0.0,
    ) -> Transfer:
        """The trajectory from ``q_now`` to ``q_goal``, checked and planned where blocked;
        ``blend``: how far before its end (m) the next motion may take over."""
        try:
            plan = plan_transfer(scene, q_now, q_goal)
        except NoPath as exc:
            raise TransferRefused(str(exc)) from exc
        trajectory = time_parameterize(
            self.robot, plan.waypoints, speed=self._speed(scene, speed), tcp_limits=self.tcp_limits
        )
        return Transfer(TrajectoryGoal(trajectory, *tolerance, blend=blend), plan)
