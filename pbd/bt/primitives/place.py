"""Place: pre-place, place, open, settle, post-place, then look where the object rests.

The target's pose comes from the scene memory when the step starts (or the
top of its stack, with ``stack``); the taught ``target_T_object`` frames and
the object's actual pose in the hand give the TCP targets, so a grasp that
was a little off does not shift the placement.

What decides success is what the camera sees after the release: from the
post-place pose if the object is in view there, else from a viewpoint above
where it should be. A placed object seen more than the place tolerance from
where it was meant to go, lower than that by more than a drop (it fell),
tilted (it tipped), or not seen at all (missing) fails the step.
"""

from __future__ import annotations

import numpy as np

from pbd import geometry
from pbd.bt.context import Placement
from pbd.bt.primitives.base import Phase, Primitive, StepFailure
from pbd.bt.primitives.clearance import require_clearance
from pbd.bt.primitives.frames import pose_to_world
from pbd.bt.primitives.look_at import camera_pose_looking_at
from pbd.cell.clearance import TABLE
from pbd.cell.interfaces import PoseGoal
from pbd.dsl.files import TaskFile
from pbd.dsl.steps import Place
from pbd.perception.scene_memory import ObjectObservation

APPROACH_SPEED = 0.3
REST_CHECK_MARGIN = 0.001
"""Allowance for perception noise when checking the rest pose against the tolerance, m."""
DROP_LIMIT = 0.01
"""Seen this much lower than meant (m): the object fell when released."""
TILT_LIMIT = np.radians(5.0)
"""Seen tilted this much from the meant attitude (rad): the object tipped."""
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
        obj_T_tcp = geometry.invert(held.pose) @ ctx.cell.arm.tcp_pose()
        pre, at, post = (
            world_T_target @ p.matrix() @ obj_T_tcp
            for p in (params.pre_place, params.place, params.post_place)
        )
        intended = world_T_target @ params.place.matrix()
        frames = {"target": world_T_target, "pre_place": pre, "place": at, "post_place": post}
        self.targets = lambda: frames
        support = target_instance or TABLE
        require_clearance(ctx, "moving to pre-place", pre, support=support)
        require_clearance(ctx, "placing", at, start=pre, support=support)
        grasp = ctx.objects[type_name].grasp
        release_width = params.release_width or grasp.gripper.opening_width
        gripper = ctx.cell.gripper
        settle = {"until": 0.0}
        placement = Placement(
            instance, target_instance or "table", 0.0, False, self.pointer,
            intended=intended, world_T_target=world_T_target, target_instance=target_instance,
        )  # fmt: skip
        looks = {"left": VERIFY_LOOKS, "moved": False}

        def release() -> None:
            gripper.move(release_width, gripper.limits.max_speed)

        def released() -> bool:
            if gripper.status().object_detected:
                return False
            estimate = ctx.memory.get(instance)
            pose = estimate.pose if estimate is not None else intended
            ctx.memory.detach(instance, pose, ctx.now())
            settle["until"] = ctx.active_time() + params.settle_time
            return True

        def settled() -> bool:
            return ctx.active_time() >= settle["until"]

        def go_above() -> bool:
            looks["moved"], looks["left"] = True, VERIFY_LOOKS
            ctx.cell.arm.set_goal(PoseGoal(self.viewpoint(intended[:3, 3]), 0.002, 0.02))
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

        return [
            self.motion("moving to pre-place", lambda: PoseGoal(pre)),
            self.motion("placing", lambda: PoseGoal(at, speed=APPROACH_SPEED)),
            Phase("opening", release, released),
            Phase("settling", lambda: None, settled),
            Phase(
                "retreating to post-place",
                lambda: ctx.cell.arm.set_goal(PoseGoal(post)),
                lambda: ctx.cell.arm.progress().arrived,
            ),
            Phase("looking at the placed object", lambda: None, seen_at_rest),
        ]

    def viewpoint(self, point: np.ndarray) -> np.ndarray:
        """The TCP pose that puts the camera above ``point``, looking down."""
        cell = self.ctx.cell
        camera = cell.camera.pose()
        tcp_T_camera = geometry.invert(cell.arm.tcp_pose()) @ camera
        wanted = camera_pose_looking_at(point, VERIFY_DISTANCE, camera[:3, 0])
        return wanted @ geometry.invert(tcp_T_camera)

    def verify(
        self, placement: Placement, seen: ObjectObservation | None, tolerance: float
    ) -> None:
        """Record what the camera saw of the placed object; fail if it is not where meant."""
        intended, instance = placement.intended, placement.object
        if seen is None:
            placement.fell = True
            placement.error_m = float("nan")
            self.announce(placement, "not seen")
            raise StepFailure(
                f"{instance} is missing after the release: not seen where it was placed "
                f"({intended[0, 3]:.3f}, {intended[1, 3]:.3f}, {intended[2, 3]:.3f}) m"
            )
        offset = seen.pose[:3, 3] - intended[:3, 3]
        placement.error_m = float(np.linalg.norm(offset))
        drop = -float(offset[2])
        tilt = float(np.arccos(np.clip(intended[:3, 2] @ seen.pose[:3, 2], -1.0, 1.0)))
        placement.fell = bool(drop > DROP_LIMIT or tilt > TILT_LIMIT)
        self.announce(placement, f"{placement.error_m * 1000:.2f} mm")
        if drop > DROP_LIMIT:
            raise StepFailure(
                f"{instance} fell when released: seen {drop * 1000:.0f} mm below where it was "
                "meant to rest"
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
        self.ctx.placements.append(placement)
        self.ctx.emit(
            "placement",
            self.pointer,
            self.label_now(),
            message,
            object=placement.object,
            error_m=placement.error_m,
        )
