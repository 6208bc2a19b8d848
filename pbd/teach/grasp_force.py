"""The demonstration grasp's force, derived from the part instead of a constant.

A fixed default force (it used to be 10 N) squeezes a light, fragile part
to its fragility limit, and the taught pressure range then has no room above
what was measured: the engine's first Grasp of the saved task reads a sample
a few pascals higher and opens the gripper. So, without ``--force`` and
without a taught force, the force comes from three things:

- the part's fragility: the squeeze aims at ``TARGET_FRACTION`` of its
  ``max_contact_pressure`` (its margin is the room the taught range needs);
- the finger contact area (the pad's overlap with the part at the grasp):
  the first squeeze is ``START_FRACTION`` of the target pressure over that
  area, so it starts low whatever the part;
- the measured pressure: once the squeeze has settled, the pad's measured
  response (Pa per N) gives the force that reaches the target, and the
  gripper squeezes again with it, up to ``MAX_STEPS`` times, never above the
  gripper's maximum. The cell's tactile watch, armed at the fragility limit,
  still stops any squeeze at the sensor's rate.

:func:`pressure_problem` is the other half: a keyframe or a save whose
measured pressure reaches the limit (``REFUSE_FRACTION`` of it) is refused
with a message that says which force to use instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pbd.cell.clearance import FRANKA_HAND, GripperGeometry
from pbd.cell.interfaces import Cell, Gripper, Tactile
from pbd.dsl.objects import ObjectType
from pbd.geometry import Matrix

TARGET_FRACTION = 0.7
"""The derived squeeze aims at this fraction of the fragility limit."""
START_FRACTION = 0.2
"""The first squeeze: this fraction of the target pressure spread over the contact area
(a pad's peak pressure is higher than its mean: start well below)."""
BAND = (0.85, 1.1)
"""A settled squeeze within this fraction of the target pressure is taken."""
MAX_STEPS = 4
"""Squeezes tried at most (a linear pad needs two)."""
REFUSE_FRACTION = 0.95
"""A measured pressure at this fraction of the limit reaches it: the taught range would
have no room above what was measured."""
FALLBACK_FORCE = 10.0
"""N, for a part without a fragility limit and a cell without a tactile sensor."""
FORCE_STEP = 0.1
"""Forces are rounded down to this (N): a diffable file and a gripper's resolution."""


def _overlap(a_lo: float, a_hi: float, b_lo: float, b_hi: float) -> float:
    return max(0.0, min(a_hi, b_hi) - max(a_lo, b_lo))


def contact_area(
    otype: ObjectType, object_T_tcp: Matrix, fingers: GripperGeometry = FRANKA_HAND
) -> float:
    """Area of one finger pad that touches the part at this grasp, m².

    The pad is the finger's inner face: ``finger[0]`` wide along the TCP's
    x, ``finger[2]`` long along its z and ending ``finger_tip`` beyond the
    TCP. The part is its box (z from 0 to its height in its own frame); the
    area is the pad's overlap with the box's extent along those two axes.
    """
    d = otype.dimensions
    half = np.array([d.x, d.y, d.z]) / 2.0
    rot, tcp = object_T_tcp[:3, :3], object_T_tcp[:3, 3]
    centre = np.array([0.0, 0.0, d.z / 2.0]) - tcp
    width, _, length = fingers.finger
    out = 1.0
    for axis, lo, hi in (
        (0, -width / 2, width / 2),
        (2, fingers.finger_tip - length, fingers.finger_tip),
    ):
        direction = rot[:, axis]
        c, h = float(centre @ direction), float(np.abs(direction) @ half)
        out *= _overlap(lo, hi, c - h, c + h)
    return out


def _round_down(force: float) -> float:
    return float(np.floor(force / FORCE_STEP + 1e-9) * FORCE_STEP)


def first_force(limit_pa: float, area_m2: float, max_force: float) -> float:
    """The first squeeze: low, from the fragility limit and the contact area."""
    guess = START_FRACTION * TARGET_FRACTION * limit_pa * max(area_m2, 1e-6)
    return min(max(_round_down(guess), FORCE_STEP), max_force)


def next_force(force: float, pressure_pa: float, target_pa: float, max_force: float) -> float:
    """The force that brings a measured squeeze to the target (the pad's response is
    taken as linear in the force: the measured Pa per N)."""
    if pressure_pa <= 0.0:
        return min(2.0 * force, max_force)
    return min(max(_round_down(force * target_pa / pressure_pa), FORCE_STEP), max_force)


def suggested_force(force: float, pressure_pa: float, limit_pa: float) -> float:
    """What to pass as ``--force`` after a squeeze measured ``pressure_pa`` at ``force``."""
    return next_force(force, pressure_pa, TARGET_FRACTION * limit_pa, float("inf"))


def pressure_problem(otype: ObjectType, measured_pa: float, force: float) -> str | None:
    """Why a grasp that measured ``measured_pa`` must not be taught, or None.

    The message names what to change: the force to close with instead.
    """
    if otype.fragility is None:
        return None
    limit = otype.fragility.max_contact_pressure
    if measured_pa < REFUSE_FRACTION * limit:
        return None
    better = suggested_force(force, measured_pa, limit)
    return (
        f"the squeeze measured {measured_pa / 1000:.1f} kPa, at {otype.name}'s fragility limit "
        f"{limit / 1000:.1f} kPa ({force:g} N): a task would stop at its first Grasp. "
        f"Open the gripper and close it again with less force: --force {better:g} "
        "(or leave --force out and the force is derived from the part)"
    )


@dataclass
class ForceSearch:
    """Closed loop on the gripper and the tactile sensor: squeeze to the target pressure.

    :meth:`begin` closes with the first force; call :meth:`settled` once per
    period while the fingers hold the part: it re-squeezes with a corrected
    force whenever the last squeeze has settled off the target, and returns
    True when the squeeze holds at :attr:`force` (what is saved).
    """

    gripper: Gripper
    tactile: Tactile
    limit_pa: float
    area_m2: float
    closing_speed: float
    force: float = 0.0
    steps: int = 0
    _last_force: float = -1.0

    @property
    def target_pa(self) -> float:
        return TARGET_FRACTION * self.limit_pa

    def begin(self) -> float:
        """Close on the part with the first force; returns it."""
        self.force = first_force(self.limit_pa, self.area_m2, self.gripper.limits.max_force)
        self._squeeze(self.force)
        return self.force

    def _squeeze(self, force: float) -> None:
        self.force = force
        self.steps += 1
        self._last_force = -1.0
        self.gripper.grasp(0.0, self.closing_speed, force)

    def settled(self) -> bool:
        """One period of the loop; True once the squeeze holds at the chosen force."""
        applied = self.gripper.status().force_n
        if applied != self._last_force:  # the squeeze is still changing
            self._last_force = applied
            return False
        pressure = self.tactile.pressure()
        lo, hi = BAND
        reached = applied >= self.force - 1e-6
        in_band = lo * self.target_pa <= pressure <= hi * self.target_pa
        at_max = (
            reached
            and self.force >= self.gripper.limits.max_force
            and pressure < hi * self.target_pa
        )
        if (reached and in_band) or at_max or self.steps >= MAX_STEPS:
            return True
        better = next_force(applied, pressure, self.target_pa, self.gripper.limits.max_force)
        if abs(better - self.force) < FORCE_STEP / 2 and reached:
            return True
        self._squeeze(better)
        return False


def force_search(
    cell: Cell,
    otype: ObjectType,
    object_T_tcp: Matrix,
    closing_speed: float,
    fingers: GripperGeometry = FRANKA_HAND,
) -> ForceSearch | None:
    """The closed loop for this part at this grasp, or None where it cannot run.

    It needs a fragility limit to aim below, a tactile sensor to measure
    and a gripper whose force is commanded; otherwise the caller closes with
    :data:`FALLBACK_FORCE` and :func:`pressure_problem` still guards the save.
    """
    if otype.fragility is None or cell.tactile is None or not cell.gripper.limits.force_control:
        return None
    area = contact_area(otype, object_T_tcp, fingers)
    return ForceSearch(
        cell.gripper, cell.tactile, otype.fragility.max_contact_pressure, area, closing_speed
    )
