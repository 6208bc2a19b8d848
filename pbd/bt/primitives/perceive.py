"""Perceive: look with the camera until the required objects are in the scene memory."""

from __future__ import annotations

from pbd.bt.primitives.base import Phase, Primitive, StepFailure
from pbd.cell.perception import describe_viewpoint
from pbd.dsl.steps import Perceive
from pbd.geometry import Matrix
from pbd.perception.scene_memory import ObjectObservation


def what_was_seen(seen: dict[str, ObjectObservation], world_T_camera: Matrix) -> str:
    """``seen from the camera at (x, y, z) m looking (dx, dy, dz): a at (x, y) m, ...``:
    what a Perceive that failed did see, so a user can tell a bad viewpoint from a
    missing object."""
    where = f"from the {describe_viewpoint(world_T_camera)}"
    if not seen:
        return f"nothing seen {where}"
    objects = ", ".join(
        f"{i} at ({o.pose[0, 3]:+.3f}, {o.pose[1, 3]:+.3f}) m" for i, o in sorted(seen.items())
    )
    return f"seen {where}: {objects}"


class PerceiveBehaviour(Primitive):
    kind = "Perceive"
    step: Perceive

    MIN_LOOK_S = 0.1
    """Look at least this long, so the memory sees an object more than once."""

    def refs(self) -> list[str]:
        return list(self.step.objects) or sorted(self.ctx.objects)

    @property
    def timeout(self) -> float | None:
        return None  # the look phase enforces its own deadline with a better message

    def found(self, ref: str, since: float) -> bool:
        """Whether ``ref`` was seen during this step with enough confidence."""
        type_name, instance = self.ctx.resolve(ref)
        if instance is not None:
            candidates = [e for e in [self.ctx.memory.get(instance)] if e is not None]
            needed = 1
        else:
            candidates = self.ctx.memory.instances(type_name)
            needed = self.step.min_count
        good = [
            e for e in candidates
            if e.last_seen >= since and e.confidence >= self.step.min_confidence
        ]  # fmt: skip
        return len(good) >= needed

    def plan(self) -> list[Phase]:
        ctx, step = self.ctx, self.step
        began = {"active": 0.0, "clock": 0.0}  # when the look begins (the arm arrived)
        seen: dict[str, ObjectObservation] = {}

        def begin() -> None:
            began.update(active=ctx.active_time(), clock=ctx.now())

        def look() -> bool:
            seen.update((o.instance_id, o) for o in ctx.look())
            refs = self.refs()
            hits = [self.found(r, began["clock"]) for r in refs]
            done = {"all": all(hits), "any": any(hits), "none": False}[step.require]
            elapsed = ctx.active_time() - began["active"]
            if done and elapsed >= self.MIN_LOOK_S:
                return True
            if elapsed >= step.timeout:
                if step.require == "none":
                    return True
                missing = [r for r, hit in zip(refs, hits, strict=True) if not hit]
                raise StepFailure(
                    f"not found within {step.timeout:g} s: {', '.join(missing)}; "
                    + what_was_seen(seen, ctx.cell.camera.pose())
                )
            return False

        return [Phase("looking", begin, look, "looking")]
