"""Clearance of the gripper and what it holds from the table and the known objects.

Pure geometry, shared by ``pbd validate --cell`` (every taught and task frame)
and the runtime (every commanded goal), so both apply the same rule.

Everything is a box. The gripper is three boxes in the TCP frame (hand body
and two fingers at an opening width; z points out of the fingers, the fingers
close along y, as on a Franka Hand); a held object is its bounding box
carried at ``tcp_T_object``; the table is a slab under z = 0 over the table
rectangle; every other object is its bounding box (origin at the centre of
the bottom face, z up, as in object libraries and the sim world).

Box against box is the separating-axis test over the 15 candidate axes (3 +
3 face normals, 9 edge-edge cross products). The signed clearance is the
largest gap along any of them:

- **overlapping**: minus the penetration depth, exact (for convex polyhedra
  the shortest translation that separates them lies along one of these axes);
- **apart**: a lower bound of the distance, exact when the nearest features
  are a face and what faces it or two edges; two aligned boxes corner to
  corner get 1/sqrt(3) of it (the tests compare with Coal's GJK). A lower
  bound errs on the safe side.

Rules that keep real work legal (``Query``): the object being grasped sits
between the fingers, and the fingers may touch it (``CONTACT_ALLOWANCE``);
a held object may rest on its support (``RESTING_TOLERANCE``), which is the
table, the target of a place or the object under a stack. Only the gripper
and the held object are modelled, not the arm's links or a camera on the
flange.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Collection, Sequence
from dataclasses import dataclass

import numpy as np

from pbd import geometry
from pbd.geometry import Matrix, interpolate

CONTACT_ALLOWANCE = 0.001
"""How far the fingers may press into the object they grasp, m (pads are compliant)."""
RESTING_TOLERANCE = 0.002
"""How far a held object may be taught into its support, m (frames are demonstrated by hand)."""
RESTING_GAP = 0.001
"""An object whose bottom is this close above or below a top face rests on it, m."""
TABLE_THICKNESS = 1.0
"""Depth of the table slab, m: deep enough that a penetration is measured from the top."""
SWEEP_STEP = 0.002
"""Largest travel of any point of the moving boxes between two samples of a sweep, m."""
TABLE = "table"
"""The table's obstacle name."""


@dataclass(frozen=True)
class Box:
    """A box: ``world_T_box`` at its centre, full ``size`` along its axes."""

    size: tuple[float, float, float]
    pose: Matrix

    def transformed(self, world_T_frame: Matrix) -> Box:
        return Box(self.size, world_T_frame @ self.pose)


def object_box(size: Sequence[float], world_T_object: Matrix) -> Box:
    """An object's bounding box: it spans z 0..size_z in its own frame, centred in x/y."""
    sx, sy, sz = (float(v) for v in size)
    return Box((sx, sy, sz), world_T_object @ geometry.transform(None, (0.0, 0.0, sz / 2)))


@dataclass(frozen=True)
class Obstacle:
    """Something the gripper and the held object must not pass through."""

    name: str
    box: Box

    @staticmethod
    def table(size_x: float, size_y: float, center_x: float, center_y: float) -> Obstacle:
        """The table top: a slab under world z = 0 over the table rectangle."""
        centre = geometry.transform(None, (center_x, center_y, -TABLE_THICKNESS / 2))
        return Obstacle(TABLE, Box((size_x, size_y, TABLE_THICKNESS), centre))

    @staticmethod
    def object(name: str, size: Sequence[float], world_T_object: Matrix) -> Obstacle:
        return Obstacle(name, object_box(size, world_T_object))


@dataclass(frozen=True)
class GripperGeometry:
    """A parallel gripper as boxes in the TCP frame; defaults are a Franka Hand.

    The hand body spans from the flange (``flange_to_tcp`` behind the TCP)
    ``hand[2]`` towards the fingers; each finger is ``finger`` = (x width,
    thickness outward from its inner face, length) and ends ``finger_tip``
    beyond the TCP. Figures from the Franka Hand's collision model.
    """

    flange_to_tcp: float = 0.1034
    hand: tuple[float, float, float] = (0.063, 0.204, 0.058)
    finger: tuple[float, float, float] = (0.022, 0.02, 0.0545)
    finger_tip: float = 0.0095

    def boxes(self, width: float) -> tuple[Box, Box, Box]:
        """(hand, finger +y, finger -y) in the TCP frame, fingers ``width`` apart."""
        hand_height = self.hand[2]
        _, ft, fl = self.finger
        hand_centre = (0.0, 0.0, -self.flange_to_tcp + hand_height / 2)
        hand = Box(self.hand, geometry.transform(None, hand_centre))
        z = self.finger_tip - fl / 2
        y = width / 2 + ft / 2
        plus = Box(self.finger, geometry.transform(None, (0.0, y, z)))
        minus = Box(self.finger, geometry.transform(None, (0.0, -y, z)))
        return hand, plus, minus


FRANKA_HAND = GripperGeometry()


@dataclass(frozen=True)
class Held:
    """The object in the hand: its type's box size and where it sits, ``tcp_T_object``."""

    name: str
    size: tuple[float, float, float]
    tcp_T_object: Matrix


def resting_on(
    size: Sequence[float], world_T_object: Matrix, obstacles: Sequence[Obstacle]
) -> str | None:
    """The obstacle an object rests on: its top face under the object's bottom centre.

    Within ``RESTING_GAP`` of height and inside the top face; the highest such
    obstacle wins (an object on a plate on the table rests on the plate).
    """
    bottom = np.asarray(world_T_object, dtype=float) @ np.array([0.0, 0.0, 0.0, 1.0])
    best, best_top = None, -math.inf
    for o in obstacles:
        local = geometry.invert(o.box.pose) @ bottom
        hx, hy, hz = (v / 2 for v in o.box.size)
        top = float((o.box.pose @ np.array([0.0, 0.0, hz, 1.0]))[2])
        if (
            abs(local[2] - hz) <= RESTING_GAP
            and abs(local[0]) <= hx
            and abs(local[1]) <= hy
            and top > best_top
        ):
            best, best_top = o.name, top
    return best


def closed_width(size: Sequence[float], tcp_T_object: Matrix) -> float:
    """The fingers' width closed on an object: its box's extent along the TCP's y axis."""
    axis_in_object = np.asarray(tcp_T_object)[:3, :3].T[:, 1]
    return float(np.abs(axis_in_object) @ np.asarray(size, dtype=float))


@dataclass(frozen=True)
class Clearance:
    """The binding clearance of a query.

    ``min_m`` is the signed clearance of the pair that comes closest to
    breaking the rules (< 0: overlapping that deep), ``allowed_m`` the contact
    the rules allow that pair (resting on a support, fingers on the grasped
    object), ``part`` the moving part (``gripper`` or the held object's name),
    ``obstacle`` what it meets, ``at`` the fraction along a swept segment.
    """

    min_m: float
    allowed_m: float = 0.0
    part: str | None = None
    obstacle: str | None = None
    at: float = 0.0

    @property
    def collides(self) -> bool:
        return self.min_m + self.allowed_m < 0.0

    def describe(self) -> str:
        """``the gripper would be 12.0 mm inside the table`` (or ``3.5 mm clear of``, ``touch``)."""
        if self.obstacle is None:
            return "nothing to collide with"
        who = "the gripper" if self.part == "gripper" else self.part
        mm = abs(self.min_m) * 1000
        if mm < 0.05:
            return f"{who} would touch {_article(self.obstacle)}"
        where = "inside" if self.min_m < 0.0 else "clear of"
        return f"{who} would be {mm:.1f} mm {where} {_article(self.obstacle)}"


def _article(name: str) -> str:
    return "the table" if name == TABLE else name


_GRIPPER_PARTS = ("gripper", "gripper", "gripper")


class Query:
    """One check's obstacles and the rules that make real work legal; ask it many poses.

    ``grasping`` is the object between the fingers (they may touch it within
    ``CONTACT_ALLOWANCE``), ``support`` what the held object may rest on
    (within ``RESTING_TOLERANCE``), ``ignore`` obstacles left out (e.g. the
    held object's own box where the scene still has it). Building a query
    packs the boxes into arrays once; each pose asked then costs a few numpy
    calls, vectorised over samples, parts and obstacles.
    """

    def __init__(
        self,
        obstacles: Sequence[Obstacle],
        *,
        gripper: GripperGeometry = FRANKA_HAND,
        held: Held | None = None,
        grasping: str | None = None,
        support: str | None = None,
        ignore: Collection[str] = (),
    ) -> None:
        kept = [o for o in obstacles if o.name not in ignore]
        self.gripper, self.held = gripper, held
        self.obstacle_names = [o.name for o in kept]
        self._o_rot = np.array([o.box.pose[:3, :3] for o in kept]).reshape(-1, 3, 3)
        self._o_centre = np.array([o.box.pose[:3, 3] for o in kept]).reshape(-1, 3)
        self._o_half = np.array([o.box.size for o in kept], dtype=float).reshape(-1, 3) / 2
        self.part_names = [*_GRIPPER_PARTS, *([held.name] if held is not None else [])]
        self._allowed = np.zeros((len(self.part_names), len(kept)))
        for j, name in enumerate(self.obstacle_names):
            if name == grasping:
                self._allowed[1:3, j] = CONTACT_ALLOWANCE  # the fingers, not the hand body
            if held is not None and name == support:
                self._allowed[3, j] = RESTING_TOLERANCE
        self._width: float | None = None

    def _parts(self, width: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(rotations, centres, half sizes) of the moving parts in the TCP frame."""
        if width != self._width:
            boxes = list(self.gripper.boxes(width))
            if self.held is not None:
                boxes.append(object_box(self.held.size, self.held.tcp_T_object))
            self._p = (
                np.array([b.pose[:3, :3] for b in boxes]),
                np.array([b.pose[:3, 3] for b in boxes]),
                np.array([b.size for b in boxes], dtype=float) / 2,
            )
            self._width = width
        return self._p

    def gaps(self, world_T_tcp: np.ndarray, width: float) -> np.ndarray:
        """Signed clearance per pose, part and obstacle, (S, P, O), for (S, 4, 4) poses."""
        poses = np.asarray(world_T_tcp, dtype=float).reshape(-1, 4, 4)
        p_rot, p_centre, p_half = self._parts(width)
        rot = poses[:, None, :3, :3] @ p_rot[None]  # (S, P, 3, 3)
        centre = np.einsum("sij,pj->spi", poses[:, :3, :3], p_centre) + poses[:, None, :3, 3]
        return box_gaps(rot, centre, p_half, self._o_rot, self._o_centre, self._o_half)

    def reach(self, width: float) -> float:
        """The farthest corner of the moving boxes from the TCP, m."""
        p_rot, p_centre, p_half = self._parts(width)
        corners = np.array(list(itertools.product((-1.0, 1.0), repeat=3)))
        offsets = np.einsum("pij,cpj->cpi", p_rot, corners[:, None, :] * p_half[None])
        return float(np.linalg.norm(offsets + p_centre[None], axis=-1).max())

    def clearance(self, world_T_tcp: Matrix, width: float) -> Clearance:
        """The binding clearance with the fingers ``width`` apart at one TCP pose."""
        return self._binding(self.gaps(world_T_tcp, width), np.zeros(1))

    def swept(self, start: Matrix, goal: Matrix, width: float) -> Clearance:
        """The binding clearance along the straight TCP segment ``start`` → ``goal``.

        Sampled so that no point of the gripper or the held object moves more
        than ``SWEEP_STEP`` from one sample to the next (turns count with the
        farthest corner's distance from the TCP), both ends included: only a
        penetration shallower than half a step (1 mm) can pass between samples.
        """
        fractions = sweep_fractions(start, goal, self.reach(width))
        return self._binding(self.gaps(interpolate(start, goal, fractions), width), fractions)

    def _binding(self, gaps: np.ndarray, fractions: np.ndarray) -> Clearance:
        if gaps.shape[2] == 0:
            return Clearance(math.inf)
        margin = gaps + self._allowed
        s, p, o = np.unravel_index(int(np.argmin(margin)), margin.shape)
        return Clearance(
            float(gaps[s, p, o]),
            float(self._allowed[p, o]),
            self.part_names[p],
            self.obstacle_names[o],
            float(fractions[s]),
        )


_NEXT = np.array([1, 2, 0])
_AFTER = np.array([2, 0, 1])


def box_gaps(
    a_rot: np.ndarray,
    a_centre: np.ndarray,
    a_half: np.ndarray,
    b_rot: np.ndarray,
    b_centre: np.ndarray,
    b_half: np.ndarray,
) -> np.ndarray:
    """Signed separating-axis gap of every box A against every box B, m.

    A: rotations (S, P, 3, 3), centres (S, P, 3), half sizes (P, 3) — P boxes
    at S samples; B: (O, 3, 3), (O, 3), (O, 3). Returns (S, P, O): the largest
    gap along the 15 axes, in A's frame with ``R = A^T B`` (Gottschalk's
    OBB test); negative is minus the penetration depth.
    """
    a_t = np.swapaxes(a_rot, -1, -2)[:, :, None]  # (S, P, 1, 3, 3)
    r = a_t @ b_rot  # (S, P, O, 3, 3): B's axes in A's frame
    t = (a_t @ (b_centre - a_centre[:, :, None])[..., None])[..., 0]  # B's centre in A's frame
    ar = np.abs(r)
    ha, hb = a_half[:, None, :], b_half  # (P, 1, 3), (O, 3)
    face_a = np.abs(t) - ha - (ar @ hb[..., None])[..., 0]
    face_b = np.abs((t[..., None, :] @ r)[..., 0, :]) - hb - (ha[..., None, :] @ ar)[..., 0, :]
    # axis a_i x b_j, of length sqrt(1 - R_ij^2); parallel edges (length 0) are skipped,
    # their face axes already cover them
    i1, i2 = _NEXT, _AFTER
    dist = np.abs(t[..., i2, None] * r[..., i1, :] - t[..., i1, None] * r[..., i2, :])
    radius = (
        ha[..., i1, None] * ar[..., i2, :]
        + ha[..., i2, None] * ar[..., i1, :]
        + hb[:, None, i1] * ar[..., i2]
        + hb[:, None, i2] * ar[..., i1]
    )
    length = np.sqrt(np.maximum(1.0 - r * r, 0.0))
    edge = np.where(length > 1e-6, (dist - radius) / np.maximum(length, 1e-6), -np.inf)
    return np.maximum(np.maximum(face_a.max(-1), face_b.max(-1)), edge.max(axis=(-2, -1)))


def sweep_fractions(start: Matrix, goal: Matrix, reach: float = 0.0) -> np.ndarray:
    """Where along ``start`` → ``goal`` a sweep samples (0 and 1 included).

    A point ``reach`` from the TCP moves at most ``travel + turn * reach``
    along the whole segment (linear in the fraction), so equal fractions of
    that over ``SWEEP_STEP`` keep every such point within a step.
    """
    travel = float(np.linalg.norm(goal[:3, 3] - start[:3, 3]))
    turn = geometry.rotation_angle(start[:3, :3], goal[:3, :3])
    n = max(1, math.ceil((travel + turn * reach) / SWEEP_STEP))
    return np.linspace(0.0, 1.0, n + 1)
