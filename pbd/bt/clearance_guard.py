"""The run-time side of the clearance rule: every commanded goal, against what is perceived.

``pbd validate --cell`` checks frames at the cell file's scene poses; at run
time a primitive checks each goal before it commands it, at the poses the
scene memory holds, with the same geometry (:mod:`pbd.cell.clearance`):

    guard = ClearanceGuard.from_cell(cell_file, objects)        # once per run
    c = guard.check(memory.instances(), tcp_now, goal, width,   # per goal
                    held=..., grasping=..., support=...)
    if c.collides:
        raise StepFailure(f"moving to pre-place: {c.describe()}")

The check sweeps the straight TCP segment from where the arm is to the goal
(what a task-space pose goal drives), so approaches and retreats count too.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from pbd import geometry
from pbd.cell.cell_file import gripper_geometry
from pbd.cell.clearance import FRANKA_HAND, Clearance, GripperGeometry, Held, Obstacle, Query
from pbd.dsl.cell import CellFile, TableSpec
from pbd.dsl.objects import ObjectType
from pbd.geometry import Matrix
from pbd.perception.resting import REST_GATE_M
from pbd.perception.scene_memory import ObjectEstimate


def table_obstacle(table: TableSpec) -> Obstacle:
    return Obstacle.table(table.size_x, table.size_y, table.center_x, table.center_y)


def table_seen_at(estimates: Iterable[ObjectEstimate]) -> float:
    """The table top's height as the objects standing on it are seen: the lowest base up to
    :data:`~pbd.perception.resting.REST_GATE_M` below z = 0, else 0.

    The arm reaches what its camera sees in the arm's own frame; where that frame is off
    (a base calibrated a few millimetres wrong), the objects on the table are seen that far
    below it, and a grasp or a place aimed at them comes as far below the table's model
    while clear of the table itself (measured on the wafer task at ``harsh``: trays seen
    2-6 mm low, their grasps refused as 2.1-4 mm inside a table the fingers did not touch).
    """
    return min(
        (
            float(e.pose[2, 3])
            for e in estimates
            if not (e.held or e.lost) and -REST_GATE_M <= e.pose[2, 3] < 0.0
        ),
        default=0.0,
    )


def scene_obstacles(
    table: Obstacle, estimates: Iterable[ObjectEstimate], objects: Mapping[str, ObjectType]
) -> list[Obstacle]:
    """The table (where the objects on it are seen) and every perceived instance that is
    neither held nor lost, as boxes."""
    estimates = list(estimates)
    low = table_seen_at(estimates)
    found = [Obstacle(table.name, table.box.transformed(geometry.transform(None, (0, 0, low))))]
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
    return Held(estimate.instance_id, (d.x, d.y, d.z), estimate.tcp_T_object(world_T_tcp))


@dataclass(frozen=True)
class ClearanceGuard:
    """What a run's goal checks share: the table, the gripper's shape, the object types."""

    table: Obstacle
    objects: Mapping[str, ObjectType]
    gripper: GripperGeometry = FRANKA_HAND

    @staticmethod
    def from_cell(cell: CellFile, objects: Mapping[str, ObjectType]) -> ClearanceGuard:
        return ClearanceGuard(
            table_obstacle(cell.scene.table), objects, gripper_geometry(cell.gripper)
        )

    def check(
        self,
        estimates: Iterable[ObjectEstimate],
        world_T_tcp: Matrix,
        goal: Matrix,
        width: float,
        *,
        held: Held | None = None,
        grasping: str | None = None,
        support: str | None = None,
        extra: Iterable[Obstacle] = (),
    ) -> Clearance:
        """The binding clearance from the TCP pose now to ``goal``, fingers ``width`` apart.

        ``held``: what the hand carries (:func:`held_in_hand`); ``grasping``: the
        instance between the open fingers; ``support``: what the held object may
        rest on (``"table"`` or an instance); ``extra``: obstacles the memory does
        not hold yet (the object just released, at its intended pose).
        """
        obstacles = [*scene_obstacles(self.table, estimates, self.objects), *extra]
        query = Query(
            obstacles, gripper=self.gripper, held=held, grasping=grasping, support=support
        )
        return query.swept(world_T_tcp, goal, width)
