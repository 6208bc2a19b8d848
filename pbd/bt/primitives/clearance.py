"""The clearance rule at run time: a goal whose path would drive the gripper or what it
holds into the table or a perceived object fails its step before the arm moves.

The same geometry as ``pbd validate --cell`` (:mod:`pbd.bt.clearance_guard`), at the
poses the scene memory holds now, from where the TCP is now to the goal.
"""

from __future__ import annotations

import numpy as np

from pbd.bt.clearance_guard import held_in_hand
from pbd.bt.context import RunContext
from pbd.bt.primitives.base import StepFailure
from pbd.cell.clearance import Held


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
