"""Grasp: pre-grasp at the perceived object, look, approach, close, verify, retreat.

Targets come from the object's pose in the scene memory when the step
starts, composed with the taught ``object_T_tcp`` frames: the taught grasp
holds wherever the object is. An object out of view is approached at its
last known pose (object permanence); at the pre-grasp the camera looks
again: a refreshed pose updates the targets (a large move sends the arm to
the new pre-grasp first), and an object missing from where the memory puts
it fails the step clearly. Closure is verified by the gripper (contact at
the object's width across the fingers, not something else) and the tactile
sensor's contact pressure (without one: contact at full force): it
must stay within the taught range for the settle time; above the maximum the
gripper opens at once (a fragile part is protected), below the minimum at
full force the closure is unstable, and closing without contact is a miss.
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status

from pbd import geometry
from pbd.bt.primitives.base import Phase, Primitive, StepFailure
from pbd.bt.primitives.clearance import (
    LANDING,
    arriving,
    first_free_transfer,
    line_goal,
    transfer_goal,
)
from pbd.bt.primitives.look_at import VIEW_TURNS, tcp_pose_viewing
from pbd.dsl.objects import ObjectType
from pbd.dsl.steps import Grasp

MAX_LOOKS = 5
"""Frames the pre-grasp look takes at most to settle a disagreement with the memory."""
LOOK_DISTANCE = 0.2
"""Camera distance of the look from above an object the pre-grasp does not show, m. The
grasp is then aimed at a near sighting: a camera mount 0.002 rad off (``shop-floor``)
moves it 0.4 mm, against 1.4 mm from a 0.7 m survey. Measured on the sorting example
(its pre-grasp shows no part) at ``shop-floor``: 22/40 trials without this look, 40/40
with it, for 11 s more a cycle (0.3 m: 16 s)."""
REPLAN_DISTANCE = 0.01
"""An object found this far (m) from where it was believed: go to its new pre-grasp first."""
WIDTH_TOLERANCE = 0.005
"""Fingers stopped this far (m) from the object's width across them: not that object."""


def width_across_fingers(otype: ObjectType, object_T_tcp: np.ndarray) -> float:
    """Extent of the object's box along the TCP's y axis (the fingers' closing axis), m."""
    d = otype.dimensions
    half = np.array([d.x, d.y, d.z]) / 2.0
    return float(2.0 * np.abs(object_T_tcp[:3, 1]) @ half)


class GraspBehaviour(Primitive):
    kind = "Grasp"
    step: Grasp

    def terminate(self, new_status: Status) -> None:
        if self.ctx.cell.tactile is not None:
            self.ctx.cell.tactile.watch(None)
        super().terminate(new_status)

    def plan(self) -> list[Phase]:
        ctx = self.ctx
        type_name, _ = ctx.resolve(self.step.object)
        params = ctx.objects[type_name].grasp
        estimate = ctx.estimate(self.step.object)
        if estimate is None:
            raise StepFailure(f"{self.step.object} is not in the scene memory (Perceive it first)")
        if estimate.held:
            if not ctx.cell.gripper.status().object_detected:
                raise StepFailure(
                    f"{estimate.instance_id} is believed held but the gripper holds nothing"
                )
            # a retried [Grasp, Place] whose Place failed with the object in the hand:
            # the grasp's postcondition holds, so the retry retries the Place
            self.note(f"{estimate.instance_id} is already in the hand: nothing to do")
            return []
        instance = estimate.instance_id
        self.instance = instance
        gripper, tactile = ctx.cell.gripper, ctx.cell.tactile
        opening = params.gripper.opening_width
        expected_width = width_across_fingers(ctx.objects[type_name], params.grasp.matrix())
        taught = [p.matrix() for p in (params.pre_grasp, params.grasp, params.post_grasp)]
        target = {"object": estimate.pose}

        def tcp(index: int) -> np.ndarray:
            return target["object"] @ taught[index]

        self.targets = lambda: {
            "object": target["object"],
            **{name: tcp(i) for i, name in enumerate(("pre_grasp", "grasp", "post_grasp"))},
        }

        # the gripper clamps a command above its maximum: "full force" is what it can give
        force = min(self.step.force or params.gripper.force, gripper.limits.max_force)
        pressure = params.pressure
        state = {"stable_since": None}

        def open_fingers() -> None:
            gripper.move(opening, gripper.limits.max_speed)

        def go(what: str, world_T_tcp: np.ndarray) -> None:
            """A checked transfer (the object's own box may touch the open fingers)."""
            goal = transfer_goal(ctx, what, world_T_tcp, grasping=instance, note=self.note)
            ctx.cell.arm.set_goal(goal)

        def open_and_go() -> None:
            open_fingers()
            go("moving to pre-grasp", tcp(0))

        def opened_and_arrived() -> bool:
            return ctx.cell.arm.progress().arrived and not gripper.status().moving

        def close() -> None:
            if tactile is not None:
                tactile.watch(pressure.max)
            gripper.grasp(0.0, params.gripper.closing_speed, force)

        def closed() -> bool:
            status = gripper.status()
            if status.object_detected:
                if abs(status.width_m - expected_width) > WIDTH_TOLERANCE:
                    open_fingers()
                    raise StepFailure(
                        f"closed on something {status.width_m * 1000:.1f} mm wide where "
                        f"{instance} is {expected_width * 1000:.1f} mm across the fingers; "
                        "gripper opened"
                    )
                return True
            if not status.moving:
                raise StepFailure(
                    f"missed grasp: fingers closed to {status.width_m * 1000:.1f} mm "
                    f"without touching {instance}"
                )
            return False

        def stable() -> bool:
            if tactile is None:  # no pad sensor: contact and force alone
                p = pressure.min if gripper.status().force_n >= force - 1e-6 else 0.0
            else:
                p = tactile.pressure()
            if p > pressure.max:
                open_fingers()
                raise StepFailure(
                    f"fragile part protected: contact pressure {p / 1000:.1f} kPa exceeds the "
                    f"taught maximum {pressure.max / 1000:.1f} kPa; gripper opened"
                )
            if not gripper.status().object_detected:
                raise StepFailure(f"lost contact with {instance} while closing")
            now = ctx.active_time()
            if p < pressure.min:
                state["stable_since"] = None
                if tactile is not None and gripper.status().force_n >= force - 1e-6:
                    open_fingers()
                    raise StepFailure(
                        f"unstable closure: contact pressure {p / 1000:.1f} kPa at full force "
                        f"stays below the taught minimum {pressure.min / 1000:.1f} kPa"
                    )
                return False
            if state["stable_since"] is None:
                state["stable_since"] = now
            if now - state["stable_since"] >= params.settle_time:
                if tactile is not None:
                    tactile.watch(None)
                tcp_now = ctx.cell.arm.tcp_pose()
                ctx.memory.attach(instance, geometry.invert(tcp_now) @ target["object"])
                return True
            return False

        def still_holding() -> bool:
            if not gripper.status().object_detected:
                raise StepFailure(f"{instance} slipped out of the gripper while retreating")
            return arriving(ctx)

        def retreat() -> None:
            what = "retreating to post-grasp"
            ctx.cell.arm.set_goal(line_goal(ctx, what, tcp(2), blend=self.step.blend))

        look = {"replanned": False, "tries": 0, "above": False}

        def refreshed() -> bool:
            """Look from the pre-grasp (or, where it does not show the object, from
            above it): the object's pose is updated, or it is not there."""
            if look["replanned"]:
                return ctx.cell.arm.progress().arrived
            last = ctx.memory.get(instance)
            seen = {o.instance_id: o for o in ctx.look()}.get(instance)
            now_est = ctx.memory.get(instance)
            if seen is not None and now_est is not None:
                if not np.allclose(seen.pose, now_est.pose, atol=1e-9):
                    # The memory holds a jump back until it is confirmed: look again.
                    look["tries"] += 1
                    if look["tries"] < MAX_LOOKS:
                        return False
                    raise StepFailure(
                        f"{instance}: {MAX_LOOKS} detections disagree with the scene memory"
                    )
                moved = float(np.linalg.norm(now_est.pose[:3, 3] - target["object"][:3, 3]))
                target["object"] = now_est.pose
                if moved > REPLAN_DISTANCE or look["above"]:
                    look["replanned"] = True
                    go("moving to the corrected pre-grasp", tcp(0))
                    return False
                return True
            if instance in ctx.eyes.expected_in_view([last]):
                p = last.pose[:3, 3]
                raise StepFailure(
                    f"{instance} is not where it was last seen: looked at its last known pose "
                    f"({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) m, seen {last.age(ctx.now()):.1f} s "
                    "ago, and did not find it"
                )
            if not look["above"]:
                return look_from_above(last.pose[:3, 3])
            # not in view from above either: trust the last known pose (permanence), and
            # approach it from the pre-grasp as taught
            look["replanned"] = True
            go("moving to pre-grasp", tcp(0))
            return False

        def look_from_above(point: np.ndarray) -> bool:
            """The pre-grasp does not show the object: look from above it before the grasp,
            so the grasp is aimed at a near sighting rather than a distant one."""
            look["above"] = True
            views = [tcp_pose_viewing(ctx.cell, point, LOOK_DISTANCE, t) for t in VIEW_TURNS]
            goal = first_free_transfer(ctx, "looking from above", views, note=self.note)
            ctx.cell.arm.set_goal(goal)
            return False

        def arrived_then_refreshed() -> bool:
            if look["above"] and not look["replanned"] and not ctx.cell.arm.progress().arrived:
                return False
            return refreshed()

        return [
            Phase(
                "opening and moving to pre-grasp", open_and_go, opened_and_arrived, takes_over=True
            ),
            Phase("looking from pre-grasp", lambda: None, arrived_then_refreshed, "looking"),
            self.motion(
                "approaching",
                lambda: line_goal(ctx, "approaching", tcp(1), landing=LANDING, grasping=instance),
            ),
            Phase("closing", close, closed, "gripper"),
            Phase("verifying closure", lambda: None, stable, "gripper"),
            Phase("retreating to post-grasp", retreat, still_holding),
        ]
