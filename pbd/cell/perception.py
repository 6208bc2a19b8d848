"""What a cell's camera sees: frames through the tag detector into world observations.

The same code serves every backend: it takes frames from the cell's
:class:`~pbd.cell.interfaces.Camera` (rendered pixels on the sim cell, a
real camera's images elsewhere) and the tag table of the object types the run
knows, never a simulator's objects.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np

from pbd.cell.interfaces import TABLE_Z, Camera, Frame
from pbd.geometry import Matrix
from pbd.perception.perceive import Perceiver, PerceptionResult, TagTable, expected_visible
from pbd.perception.scene_memory import ObjectEstimate, ObjectObservation, SceneMemory


class CellPerception:
    """One camera, one tag table: observations of the objects in view."""

    def __init__(self, camera: Camera, tags: TagTable) -> None:
        self.camera = camera
        self.tags = tags
        self.perceiver = Perceiver(camera.model, tags, surface_z=TABLE_Z)
        self.last_frame: Frame | None = None
        """The frame of the latest look, and what it saw (recorders show them)."""
        self.last_observations: list[ObjectObservation] = []
        self._watchers: list[Callable[[np.ndarray, PerceptionResult], None]] = []

    def watch(self, callback: Callable[[np.ndarray, PerceptionResult], None]) -> None:
        """Call ``callback(image, result)`` with every frame perceived (a live camera view).

        It runs on the caller's thread inside ``observe``: keep it short, and copy the
        image if it is used after the next capture (a camera may reuse its buffer)."""
        self._watchers.append(callback)

    def observe(self, priors: Mapping[str, Matrix] | None = None) -> list[ObjectObservation]:
        """Capture a frame and perceive it: world-frame observations of what is in view."""
        frame = self.last_frame = self.camera.capture()
        result = self.perceiver.perceive(frame.image, frame.world_T_camera, frame.stamp, priors)
        self.last_observations = result.observations
        for watcher in self._watchers:
            watcher(frame.image, result)
        return result.observations

    def update(self, memory: SceneMemory, now: float) -> list[ObjectObservation]:
        """One frame into a scene memory, the way every caller should look.

        The memory's own estimates are the detector's priors (they resolve the
        pose ambiguity and guide re-detection); instances it expected in view
        but did not find lose confidence.
        """
        estimates = [e for e in memory.instances() if not e.held]
        observations = self.observe({e.instance_id: e.pose for e in estimates})
        memory.update(observations, now)
        seen = {o.instance_id for o in observations}
        missed = [i for i in self.expected_in_view(estimates) if i not in seen]
        if missed:
            memory.mark_not_seen(missed, now)
        return observations

    def expected_in_view(
        self, estimates: list[ObjectEstimate], world_T_camera: Matrix | None = None
    ) -> list[str]:
        """Instances whose believed pose puts a decodable tag in the image (from here, or
        from ``world_T_camera``)."""
        pose = self.camera.pose() if world_T_camera is None else world_T_camera
        return expected_visible(self.camera.model, pose, self.tags, estimates)


def describe_viewpoint(world_T_camera: Matrix) -> str:
    """``camera at (x, y, z) m looking (dx, dy, dz)``: where a frame was taken from, in
    world coordinates, so a person can tell a bad viewpoint from a missing object."""
    p = np.round(world_T_camera[:3, 3], 3) + 0.0  # + 0.0: no "-0.000"
    z = np.round(world_T_camera[:3, 2], 2) + 0.0
    return (
        f"camera at ({p[0]:+.3f}, {p[1]:+.3f}, {p[2]:+.3f}) m looking "
        f"({z[0]:+.2f}, {z[1]:+.2f}, {z[2]:+.2f})"
    )
