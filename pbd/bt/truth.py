"""Ground-truth placement errors for sim reports: a listener, never a decision.

A Place step decides from what the camera sees after the release. On a cell
that declares :class:`~pbd.cell.interfaces.GroundTruth` (the simulator), this
listener adds to each placement the true error: where the object really is
against where the task meant it to go on the target's true pose, so the
report shows perception error and placement error apart.
"""

from __future__ import annotations

import numpy as np

from pbd import geometry
from pbd.bt.context import Event, Placement
from pbd.cell.interfaces import GroundTruth


class TruthReport:
    """Fills ``true_error_m`` of each placement as it is announced."""

    def __init__(self, truth: GroundTruth, placements: list[Placement]) -> None:
        self.truth = truth
        self.placements = placements

    def __call__(self, event: Event) -> None:
        if event.kind != "placement" or not self.placements:
            return
        placement = self.placements[-1]
        if placement.intended is None:
            return
        meant = placement.intended
        if placement.target_instance is not None and placement.world_T_target is not None:
            true_target = self.truth.pose(placement.target_instance)
            meant = true_target @ geometry.invert(placement.world_T_target) @ meant
        actual = self.truth.pose(placement.object)
        placement.true_error_m = float(np.linalg.norm(actual[:3, 3] - meant[:3, 3]))
