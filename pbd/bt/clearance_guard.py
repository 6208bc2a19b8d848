"""The run-time side of the clearance rule: obstacles from what the cell has perceived.

``pbd validate --cell`` checks frames at the cell file's scene poses; at run
time the primitives check every goal they command at the poses the scene
memory holds, with the same geometry (:mod:`pbd.cell.clearance`). These two
helpers turn the memory's beliefs into that geometry's inputs; the primitive
then asks ``Query(...).swept(world_T_tcp_now, goal, width)`` before it
commands the goal and fails the step when the answer ``collides``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from pbd import geometry
from pbd.cell.clearance import Held, Obstacle
from pbd.dsl.objects import ObjectType
from pbd.geometry import Matrix
from pbd.perception.scene_memory import ObjectEstimate


def scene_obstacles(
    table: Obstacle, estimates: Iterable[ObjectEstimate], objects: Mapping[str, ObjectType]
) -> list[Obstacle]:
    """The table and every perceived instance that is neither held nor lost, as boxes."""
    found = [table]
    for e in estimates:
        otype = objects.get(e.object_type)
        if otype is None or e.held or e.lost:
            continue
        d = otype.dimensions
        found.append(Obstacle.object(e.instance_id, (d.x, d.y, d.z), e.pose))
    return found


def held_in_hand(estimate: ObjectEstimate, otype: ObjectType, world_T_tcp: Matrix) -> Held:
    """The held object as the memory has it in the hand (not as taught)."""
    d = otype.dimensions
    return Held(estimate.instance_id, (d.x, d.y, d.z), geometry.invert(world_T_tcp) @ estimate.pose)
