"""What the teaching session sees: the scene memory, fed the way the engine feeds it.

The camera's frames go into the memory through
:meth:`pbd.cell.perception.CellPerception.update` (the memory's estimates as the
detector's priors, instances expected in view and not seen marked so) and held
objects follow the TCP after every tick, exactly as in a run. On top, the
session keeps each static object's recent observations: the pose taught
against is their mean (perception noise averages out).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from pbd.cell.cell_file import tag_table
from pbd.cell.interfaces import Cell
from pbd.cell.perception import CellPerception
from pbd.dsl.objects import ObjectType
from pbd.geometry import Matrix
from pbd.perception.scene_memory import ObjectEstimate, ObjectObservation, SceneMemory, nearest

AVERAGE_OVER = 10
"""Recent observations of a static object averaged into the pose taught against."""
MOVED_M = 0.003
"""An observation this far (m) from the previous one: the object moved, start afresh."""


def mean_pose(poses: list[Matrix]) -> Matrix:
    """Mean of nearby poses: mean position, rotation = the mean matrix projected on SO(3)."""
    out = np.eye(4)
    out[:3, 3] = np.mean([p[:3, 3] for p in poses], axis=0)
    u, _, vt = np.linalg.svd(np.mean([p[:3, :3] for p in poses], axis=0))
    r = u @ vt
    if np.linalg.det(r) < 0:
        u[:, -1] = -u[:, -1]
        r = u @ vt
    out[:3, :3] = r
    return out


class TeachScene:
    """The scene memory of a session, its camera, and the recent poses of what it saw."""

    def __init__(self, cell: Cell, objects: dict[str, ObjectType]) -> None:
        self.cell = cell
        self.objects = objects
        self.memory = SceneMemory()
        self.eyes = CellPerception(cell.camera, tag_table(objects))
        self.last_perceived: list[ObjectObservation] = []
        self._recent: dict[str, deque[Matrix]] = {}
        self.sightings: dict[str, Matrix] = {}
        """Each instance's first sighting: the TCP pose it was seen from (with the hand
        empty if it ever was), where a task can look for it again."""
        self._sighted_empty: set[str] = set()

    def after_tick(self, now: float) -> None:
        """Held objects follow the TCP (the engine's post-tick update)."""
        self.memory.update_held(self.cell.arm.tcp_pose(), now)

    def look(self, now: float) -> list[ObjectObservation]:
        """One camera frame into the memory; the observations also join the recent poses."""
        self.last_perceived = self.eyes.update(self.memory, now)
        tcp = self.cell.arm.tcp_pose()
        empty = not any(e.held for e in self.memory.instances())
        for obs in self.last_perceived:
            if obs.instance_id not in self._sighted_empty and (
                empty or obs.instance_id not in self.sightings
            ):
                self.sightings[obs.instance_id] = np.array(tcp, dtype=float)
                if empty:
                    self._sighted_empty.add(obs.instance_id)
            recent = self._recent.setdefault(obs.instance_id, deque(maxlen=AVERAGE_OVER))
            if recent and np.linalg.norm(recent[-1][:3, 3] - obs.pose[:3, 3]) > MOVED_M:
                recent.clear()  # it moved: only the observations at the new place count
            recent.append(np.array(obs.pose, dtype=float))
        return self.last_perceived

    def latched_pose(self, est: ObjectEstimate) -> Matrix:
        """The object's pose to teach against: the mean of its recent observations.

        A static object seen a few times is located better by the average
        (perception noise averages out) than by the latest detection.
        """
        recent = self._recent.get(est.instance_id)
        if not recent or est.held:
            return est.pose.copy()
        return mean_pose(list(recent))

    def in_view(self) -> tuple[str, ...]:
        """The instances the latest look saw, not held."""
        held = {e.instance_id for e in self.memory.instances() if e.held}
        return tuple(sorted({o.instance_id for o in self.last_perceived} - held))

    def known_types(self) -> tuple[str, ...]:
        """The object types in the memory, not held."""
        return tuple(sorted({e.object_type for e in self.memory.instances() if not e.held}))

    def object_in_view(self, *, exclude: str | None = None) -> ObjectEstimate | None:
        """The known object nearest the TCP (not held, not ``exclude``)."""
        known = [
            e
            for e in self.memory.instances()
            if not e.held
            and not e.lost
            and e.instance_id != exclude
            and e.object_type in self.objects
        ]
        return nearest(known, self.cell.arm.tcp_pose()[:3, 3])

    def target_under(self, held: str) -> ObjectEstimate | None:
        """The known object nearest below the held one, in the horizontal plane."""
        obj = self.memory.get(held)
        if obj is None:
            return None
        known = [
            e
            for e in self.memory.instances()
            if not e.held and e.instance_id != held and e.object_type in self.objects
        ]
        return nearest(known, obj.pose[:3, 3], planar=True)
