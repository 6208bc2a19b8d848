"""Place: pre-place, place, open, settle, post-place, then check where the object rests.

The target's pose comes from the scene memory when the step starts (or the
top of its stack, with ``stack``); the taught ``target_T_object`` frames and
the object's actual pose in the hand give the TCP targets, so a grasp that
was a little off does not shift the placement.
"""

from __future__ import annotations

import numpy as np

from pbd import geometry
from pbd.bt.context import Placement
from pbd.bt.primitives.base import Phase, Primitive, StepFailure
from pbd.bt.primitives.frames import pose_to_world
from pbd.cell.arm import PoseGoal
from pbd.dsl.files import TaskFile
from pbd.dsl.steps import Place

APPROACH_SPEED = 0.3
REST_CHECK_MARGIN = 0.001
"""Allowance for perception noise when checking the rest pose against the tolerance, m."""


class PlaceBehaviour(Primitive):
    kind = "Place"
    step: Place

    def __init__(self, *args, task: TaskFile, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.task = task

    def target(self) -> tuple[np.ndarray, str, str | None]:
        """(world_T_target, placement key, target instance or None) at the step's start."""
        ctx, step = self.ctx, self.step
        if step.at is not None:
            return pose_to_world(ctx, self.task.poses[step.at]), "table", None
        estimate = ctx.estimate(step.on)
        if estimate is None:
            raise StepFailure(f"target {step.on} is not in the scene memory (Perceive it first)")
        instance = ctx.stack_top(estimate.instance_id) if step.stack else estimate.instance_id
        top = ctx.memory.get(instance)
        return top.pose, top.object_type, instance

    def plan(self) -> list[Phase]:
        ctx, step = self.ctx, self.step
        type_name, _ = ctx.resolve(step.object)
        held = ctx.estimate(step.object, exclude_held=False)
        if held is None or not held.held:
            raise StepFailure(f"{step.object} is not held (Grasp it first)")
        instance = held.instance_id
        world_T_target, key, target_instance = self.target()
        params = ctx.objects[type_name].place_on.get(key)
        if params is None:
            raise StepFailure(f"{type_name} has no taught placement on {key!r}")
        obj_T_tcp = geometry.invert(held.pose) @ ctx.cell.arm.tcp_pose()
        pre, at, post = (
            world_T_target @ p.matrix() @ obj_T_tcp
            for p in (params.pre_place, params.place, params.post_place)
        )
        intended = world_T_target @ params.place.matrix()
        grasp = ctx.objects[type_name].grasp
        release_width = params.release_width or grasp.gripper.opening_width
        gripper = ctx.cell.gripper
        settle = {"until": 0.0}

        def release() -> None:
            gripper.move(release_width)

        def released() -> bool:
            if gripper.status().object_detected:
                return False
            pose = held_pose()
            ctx.memory.detach(instance, pose, ctx.now())
            settle["until"] = ctx.active_time() + params.settle_time
            return True

        def held_pose() -> np.ndarray:
            estimate = ctx.memory.get(instance)
            return estimate.pose if estimate is not None else intended

        def settled() -> bool:
            return ctx.active_time() >= settle["until"]

        def check_rest() -> bool:
            if not ctx.cell.arm.progress().arrived:
                return False
            self.check_rest(instance, intended, world_T_target, target_instance, params.tolerance)
            if target_instance is not None:
                ctx.stacks[target_instance] = instance
            return True

        return [
            self.motion("moving to pre-place", lambda: PoseGoal(pre)),
            self.motion("placing", lambda: PoseGoal(at, speed=APPROACH_SPEED)),
            Phase("opening", release, released),
            Phase("settling", lambda: None, settled),
            Phase(
                "retreating to post-place",
                lambda: ctx.cell.arm.set_goal(PoseGoal(post)),
                check_rest,
            ),
        ]

    def check_rest(
        self,
        instance: str,
        intended: np.ndarray,
        world_T_target: np.ndarray,
        target: str | None,
        tolerance: float,
    ) -> None:
        """Record where the object came to rest; fail if it fell or missed the target.

        The report's error is against the target's true pose (what the task
        meant), so perception error of the target counts against us.
        """
        ctx = self.ctx
        release = next((r for r in reversed(ctx.cell.releases) if r.instance_id == instance), None)
        truth = intended
        if target is not None:
            truth = ctx.cell.true_pose(target) @ geometry.invert(world_T_target) @ intended
        error = float(np.linalg.norm(ctx.cell.true_pose(instance)[:3, 3] - truth[:3, 3]))
        fell = release is not None and release.fell
        placement = Placement(instance, target or "table", error, bool(fell), self.pointer)
        ctx.placements.append(placement)
        ctx.emit(
            "placement",
            self.pointer,
            self.label_now(),
            f"{error * 1000:.2f} mm",
            object=instance,
            error_m=error,
        )
        if fell:
            raise StepFailure(
                f"{instance} fell when released ({release.drop_m * 1000:.0f} mm drop)"
            )
        seen = {o.instance_id: o for o in ctx.look()}.get(instance)
        if seen is not None:  # the detection itself, not the memory's (outlier-guarded) belief
            off = float(np.linalg.norm(seen.pose[:3, 3] - intended[:3, 3]))
            if off > tolerance + REST_CHECK_MARGIN:
                raise StepFailure(
                    f"{instance} came to rest {off * 1000:.1f} mm from where it was meant to go"
                )
