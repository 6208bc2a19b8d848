"""The clearance rules at run time: a goal whose motion would drive the arm, the gripper
or what it holds into something fails its step before the arm moves.

The same geometry as ``pbd validate --cell`` at the poses the scene memory holds now:
straight TCP lines (approaches, retreats) against the hand's clearance
(:mod:`pbd.bt.clearance_guard`); transfers in joint space against the whole arm, and
planned around what blocks them (:mod:`pbd.bt.motion_guard`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from pbd.bt.clearance_guard import held_in_hand
from pbd.bt.context import RunContext
from pbd.bt.motion_guard import ARRIVAL, MotionGuard, TransferRefused
from pbd.bt.primitives.base import Phase, Primitive, StepFailure, passing
from pbd.cell.clearance import Held
from pbd.cell.interfaces import Goal, JointGoal, PoseGoal, TrajectoryGoal
from pbd.motion.scene import MotionScene

LANDING = (0.02, 0.3)
"""An approach's (to a grasp, to a place) last 2 cm at 0.3 of its speed: it closes in on a
contact as gently as the slow approaches did, and covers the rest at full speed."""
TAKE_OVER_AHEAD = 0.15
"""How long before a motion that may be blended comes within its blend of where it
begins to slow for its end (s) its step counts it done, so that the next step's motion
takes over while there is room to slow for the corner: the next motion's planning and
:data:`TAKE_OVER_MARGIN`."""
TAKE_OVER_MARGIN = 0.1
"""How far ahead on the passing motion's clock (s), from when the next motion is planned,
it takes over: the time a real arm's controller may need to have it (too late, the arm
stops at the corner)."""


def arriving(ctx: RunContext) -> bool:
    """Whether the arm has arrived, or is :data:`TAKE_OVER_AHEAD` from coming within the
    blend of where a motion that may be blended begins to slow for its end (a step that
    ends with one ends then: the next step's first motion takes over, or the step waits
    for the arm)."""
    arm = ctx.cell.arm
    progress = arm.progress()
    if progress.arrived:
        return True
    goal = passing(ctx)
    if goal is None:
        return False
    trajectory = goal.trajectory
    q, dq = trajectory.sample(trajectory.slows_at)
    speed = float(np.linalg.norm((arm.model.jacobian(q) @ dq)[:3]))
    ahead = TAKE_OVER_AHEAD + goal.blend / max(speed, 1e-3)
    return progress.elapsed >= trajectory.slows_at - ahead


def held_now(ctx: RunContext) -> Held | None:
    """What the hand carries, as the scene memory has it."""
    held = next((e for e in ctx.memory.instances() if e.held), None)
    if held is None or held.object_type not in ctx.objects:
        return None
    return held_in_hand(held, ctx.objects[held.object_type], ctx.cell.arm.tcp_pose())


def require_clearance(
    ctx: RunContext,
    what: str,
    goal: np.ndarray,
    *,
    start: np.ndarray | None = None,
    support: str | None = None,
) -> None:
    """Fail the step if the straight TCP path ``start`` (default: now) -> ``goal`` collides."""
    if ctx.clearance is None:
        return
    width = ctx.cell.gripper.status().width_m
    clearance = ctx.clearance.check(
        ctx.memory.instances(),
        ctx.cell.arm.tcp_pose() if start is None else start,
        goal,
        width,
        held=held_now(ctx),
        support=support,
    )
    if clearance.collides:
        raise StepFailure(f"{what}: {clearance.describe()}; the arm did not move there")


def transfer_goal(
    ctx: RunContext,
    what: str,
    target: np.ndarray | JointGoal,
    *,
    grasping: str | None = None,
    support: str | None = None,
    speed: float = 1.0,
    tolerance: tuple[float, float] | None = None,
    blend: float = 0.0,
    note=None,
) -> Goal:
    """The goal that takes the arm to ``target`` (a world TCP pose, or joints) as a checked
    transfer; a :class:`StepFailure` naming why when it cannot be made. Where the arm is
    still passing the end of a motion that may be blended, the transfer is planned from
    that end and takes over from the motion without stopping where it can.

    ``note``: told what was planned when the straight joint motion was blocked.
    ``blend``: how far before its end (m) the next motion may take over from this one.
    Without a motion guard (a cell with no collision model) the goal is the plain one.
    """
    guard = ctx.motion
    if guard is None:
        if isinstance(target, JointGoal):
            return target
        require_clearance(ctx, what, target, support=support)
        if tolerance is None:
            return PoseGoal(target, speed=speed)
        return PoseGoal(target, *tolerance, speed=speed)
    before = passing(ctx)
    q_from = None if before is None else before.trajectory.end
    q_now, scene = _scene_now(ctx, guard, grasping, support, q_from)
    try:
        if isinstance(target, JointGoal):
            transfer = guard.transfer_to_joints(
                scene, q_now, target.q, speed=target.speed, blend=blend
            )
        else:
            arrival = ARRIVAL if tolerance is None else tolerance
            transfer = guard.transfer(
                scene, q_now, target, speed=speed, tolerance=arrival, blend=blend
            )
    except TransferRefused as refused:
        raise StepFailure(f"{what}: {refused}; the arm did not move there") from refused
    plan = transfer.plan
    if plan.planned and note is not None and plan.blocked_by is not None:
        note(
            f"{what}: the straight motion was blocked ({plan.blocked_by.describe()}); "
            f"planned around it through {len(plan.waypoints) - 2} waypoint(s)"
        )
    goal = transfer.goal
    if before is None or not isinstance(goal, TrajectoryGoal):
        return goal
    at = ctx.cell.arm.progress().elapsed + TAKE_OVER_MARGIN  # once the transfer is planned
    return guard.take_over(scene, before, at, goal)


def _scene_now(
    ctx: RunContext,
    guard: MotionGuard,
    grasping: str | None,
    support: str | None,
    q_from: np.ndarray | None = None,
) -> tuple[np.ndarray, MotionScene]:
    """The joints a motion starts from (now, or ``q_from``: the end of the motion the arm
    is passing) and the motion scene it is checked in."""
    arm = ctx.cell.arm
    q_now = arm.state().q if q_from is None else q_from
    scene = guard.scene_from(
        ctx.memory.instances(),
        q_now,
        arm.tcp_pose(),  # what is held, where it is in the hand now
        width=ctx.cell.gripper.status().width_m,
        grasping=grasping,
        support=support,
    )
    return q_now, scene


def line_goal(
    ctx: RunContext,
    what: str,
    goal: np.ndarray,
    *,
    speed: float = 1.0,
    grasping: str | None = None,
    support: str | None = None,
    landing: tuple[float, float] | None = None,
    blend: float = 0.0,
) -> Goal:
    """The goal of a straight TCP line (an approach, a retreat) from where the arm is:
    the checked joint path as a trajectory once the whole arm is proven clear along it;
    a :class:`StepFailure` if it is not. Without a motion guard, the plain pose goal.
    ``landing`` = (metres, speed): the last metres slowed to that fraction (a contact);
    ``blend``: how far before its end (m) the next motion may take over from it."""
    guard = ctx.motion
    if guard is None:
        return PoseGoal(goal, speed=speed if landing is None else landing[1])
    q_now, scene = _scene_now(ctx, guard, grasping, support)
    try:
        start = ctx.cell.arm.tcp_pose()
        return guard.line(scene, q_now, start, goal, speed=speed, landing=landing, blend=blend)
    except TransferRefused as refused:
        raise StepFailure(f"{what}: {refused}; the arm did not move there") from refused


def first_free_transfer(ctx: RunContext, what: str, targets: list[np.ndarray], **rules) -> Goal:
    """The transfer to the first of ``targets`` that can be made (views of one point from
    several headings); the first one's failure when none can."""
    first: StepFailure | None = None
    for target in targets:
        try:
            return transfer_goal(ctx, what, target, **rules)
        except StepFailure as failure:
            first = first or failure
    assert first is not None
    raise first


def transfer_phase(
    primitive: Primitive,
    name: str,
    target: Callable[[], np.ndarray | JointGoal],
    **rules,
) -> Phase:
    """A phase that makes a checked transfer to ``target()`` (computed when it starts)."""
    ctx = primitive.ctx
    arm = ctx.cell.arm

    def start() -> None:
        arm.set_goal(transfer_goal(ctx, name, target(), note=primitive.note, **rules))

    done = (lambda: arriving(ctx)) if rules.get("blend") else (lambda: arm.progress().arrived)
    return Phase(name, start, done, takes_over=True)
