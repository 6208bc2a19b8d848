"""Place: pre-place, place, open, settle, post-place, then look where the object rests.

The target's pose comes from the scene memory when the step starts (or the
top of its stack, with ``stack``); the taught ``target_T_object`` frames and
the object's actual pose in the hand give the TCP targets, so a grasp that
was a little off does not shift the placement.

Before the approach, the camera looks from the pre-place: a target seen from
there (nearer than the survey that found it) corrects the frames.

What decides success is what the camera sees after the release: from the
post-place pose if the object is in view there, else from a viewpoint above
where it should be. A placed object seen more than the place tolerance across
its support from where it was meant to go, lower than that by more than a drop
(it fell) or higher (it rests on something else), tilted (it tipped), or not
seen at all (missing) fails the step.
"""

from __future__ import annotations

import numpy as np

from pbd import geometry
from pbd.bt.context import Placement
from pbd.bt.primitives.base import Phase, Primitive, StepFailure
from pbd.bt.primitives.clearance import (
    LANDING,
    first_free_transfer,
    line_goal,
    require_clearance,
    transfer_phase,
)
from pbd.bt.primitives.frames import pose_to_world
from pbd.bt.primitives.look_at import VIEW_TURNS, tcp_pose_viewing
from pbd.cell.clearance import TABLE
from pbd.dsl.files import TaskFile
from pbd.dsl.steps import Place
from pbd.perception.scene_memory import ObjectObservation

REST_CHECK_MARGIN = 0.001
"""Allowance for perception noise when checking the rest pose against the tolerance, m."""
DROP_LIMIT = 0.01
"""Seen this much lower than meant (m): the object fell when released (this much higher:
it rests on something else)."""
TILT_LIMIT = np.radians(5.0)
"""Seen tilted this much from the meant attitude (rad): the object tipped."""
NOTED_CORRECTION = 0.0005
"""A correction from the pre-place look this large (m) is said in the run report."""
VERIFY_DISTANCE = 0.3
"""Camera distance of the viewpoint above a placed object, m."""
VERIFY_LOOKS = 5
"""Frames taken to find the placed object before it counts as missing."""


class PlaceBehaviour(Primitive):
    kind = "Place"
    step: Place

    task: TaskFile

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
        obj_T_tcp = geometry.invert(held.tcp_T_object(ctx.cell.arm.tcp_pose()))
        frames: dict[str, np.ndarray] = {}

        def aim(world_T_target: np.ndarray) -> None:
            """The TCP frames and the intended rest pose on the target where it is seen."""
            pre, at, post = (
                world_T_target @ p.matrix() @ obj_T_tcp
                for p in (params.pre_place, params.place, params.post_place)
            )
            frames.update(target=world_T_target, pre_place=pre, place=at, post_place=post)
            placement.intended = world_T_target @ params.place.matrix()
            placement.world_T_target = world_T_target

        support = target_instance or TABLE
        placement = Placement(
            instance, target_instance or "table", 0.0, False, self.pointer,
            target_instance=target_instance,
        )  # fmt: skip
        aim(world_T_target)
        self.targets = lambda: frames
        require_clearance(
            ctx, "placing", frames["place"], start=frames["pre_place"], support=support
        )
        grasp = ctx.objects[type_name].grasp
        release_width = params.release_width or grasp.gripper.opening_width
        gripper = ctx.cell.gripper
        settle = {"until": 0.0}
        looks = {"left": VERIFY_LOOKS, "moved": False}

        def release() -> None:
            gripper.move(release_width, gripper.limits.max_speed)

        def released() -> bool:
            if gripper.status().object_detected:
                return False
            estimate = ctx.memory.get(instance)
            pose = estimate.pose if estimate is not None else placement.intended
            ctx.memory.detach(instance, pose, ctx.now())
            settle["until"] = ctx.active_time() + params.settle_time
            return True

        def settled() -> bool:
            return ctx.active_time() >= settle["until"]

        def go_above() -> bool:
            looks["moved"], looks["left"] = True, VERIFY_LOOKS
            point = placement.intended[:3, 3]
            views = [tcp_pose_viewing(ctx.cell, point, VERIFY_DISTANCE, t) for t in VIEW_TURNS]
            goal = first_free_transfer(ctx, "looking at the placed object", views, note=self.note)
            ctx.cell.arm.set_goal(goal)
            return False

        def seen_at_rest() -> bool:
            """Look until the placed object is seen; go above it if it is not in view."""
            if not ctx.cell.arm.progress().arrived:
                return False
            estimate = ctx.memory.get(instance)
            in_view = estimate is not None and instance in ctx.eyes.expected_in_view([estimate])
            if not (in_view or looks["moved"]):
                return go_above()
            seen = {o.instance_id: o for o in ctx.look()}.get(instance)
            if seen is None:
                looks["left"] -= 1
                if looks["left"] > 0:
                    return False
                if not looks["moved"]:
                    return go_above()
            self.verify(placement, seen, params.tolerance)
            if target_instance is not None:
                ctx.stacks[target_instance] = instance
            return True

        def target_refreshed() -> bool:
            """Look from the pre-place: the target seen from near corrects the frames."""
            if target_instance is None:
                return True
            seen = {o.instance_id: o for o in ctx.look()}.get(target_instance)
            estimate = ctx.memory.get(target_instance)
            if seen is not None and estimate is not None and not estimate.held:
                before = frames["place"][:3, 3].copy()
                aim(estimate.pose)
                require_clearance(
                    ctx, "placing", frames["place"], start=frames["pre_place"], support=support
                )
                shift = float(np.linalg.norm(frames["place"][:3, 3] - before))
                if shift >= NOTED_CORRECTION:
                    self.note(
                        f"{target_instance} seen again from the pre-place: the place pose "
                        f"moved {shift * 1000:.1f} mm"
                    )
            return True

        return [
            transfer_phase(
                self, "moving to pre-place", lambda: frames["pre_place"], support=support
            ),
            Phase("looking from pre-place", lambda: None, target_refreshed, "looking"),
            self.motion(
                "realigning at pre-place",
                lambda: line_goal(ctx, "realigning at pre-place", frames["pre_place"]),
            ),
            self.motion(
                "placing",
                lambda: line_goal(
                    ctx, "placing", frames["place"], landing=LANDING, support=support
                ),
            ),
            Phase("opening", release, released, "gripper"),
            Phase("settling", lambda: None, settled, "waiting"),
            Phase(
                "retreating to post-place",
                lambda: ctx.cell.arm.set_goal(
                    line_goal(
                        ctx, "retreating to post-place", frames["post_place"], grasping=instance
                    )
                ),
                lambda: ctx.cell.arm.progress().arrived,
            ),
            Phase("looking at the placed object", lambda: None, seen_at_rest, "looking"),
        ]

    def verify(
        self, placement: Placement, seen: ObjectObservation | None, tolerance: float
    ) -> None:
        """Record what the camera saw of the placed object; fail if it is not where meant."""
        intended, instance = placement.intended, placement.object
        placement.tolerance_m = tolerance
        if seen is None:
            placement.fell = True
            placement.error_m = float("nan")
            self.announce(placement, "not seen")
            raise StepFailure(
                f"{instance} is missing after the release: not seen where it was placed "
                f"({intended[0, 3]:.3f}, {intended[1, 3]:.3f}, {intended[2, 3]:.3f}) m"
            )
        offset = seen.pose[:3, 3] - intended[:3, 3]
        up = intended[:3, 2]
        drop = -float(offset @ up)
        # On its support the object can only be off across it: the height the camera
        # gives differs from the support's by the arm's and the mount's calibration
        # (1-2 mm at shop-floor) however well it rests, so it decides falls, not accuracy.
        placement.error_m = float(np.linalg.norm(offset + drop * up))
        tilt = float(np.arccos(np.clip(intended[:3, 2] @ seen.pose[:3, 2], -1.0, 1.0)))
        placement.fell = bool(drop > DROP_LIMIT or tilt > TILT_LIMIT)
        self.announce(placement, f"{placement.error_m * 1000:.2f} mm")
        if drop > DROP_LIMIT:
            raise StepFailure(
                f"{instance} fell when released: seen {drop * 1000:.0f} mm below where it was "
                "meant to rest"
            )
        if -drop > DROP_LIMIT:
            raise StepFailure(
                f"{instance} rests on something else: seen {-drop * 1000:.0f} mm above where "
                "it was meant to rest"
            )
        if tilt > TILT_LIMIT:
            raise StepFailure(
                f"{instance} tipped over when released: seen tilted {np.degrees(tilt):.0f} deg"
            )
        if placement.error_m > tolerance + REST_CHECK_MARGIN:
            raise StepFailure(
                f"{instance} came to rest {placement.error_m * 1000:.1f} mm from where it was "
                f"meant to go (tolerance {tolerance * 1000:.1f} mm)"
            )

    def announce(self, placement: Placement, message: str) -> None:
        placement.time_s = self.ctx.now()
        self.ctx.placements.append(placement)
        self.ctx.emit(
            "placement",
            self.pointer,
            self.label_now(),
            message,
            object=placement.object,
            error_m=placement.error_m,
        )
