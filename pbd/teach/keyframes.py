"""Keyframes of a demonstration, relative to the perceived object, into primitive parameters.

The operator teleoperates to pre-grasp, grasp and post-grasp (and pre-place,
place, post-place) and presses a button at each. A grasp keyframe is stored
as ``object_T_tcp`` against the object's pose *latched when the first grasp
keyframe is taken* (the perceived pose on the table: the object is carried
away by post-grasp). A place keyframe is ``target_T_object`` of the held
object, the object's pose in the TCP being the one measured when the
fingers closed. While the demonstration grasp holds, the tactile sensor's
readings give the pressure range (observed min/max widened by a margin,
clamped to the object's fragility).

People cannot put a pre-grasp exactly on the approach axis; the frame rules
allow 2 mm. :func:`align_grasp` / :func:`align_place` snap small deviations
(and report each correction); large ones are left for the checks to refuse.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pbd import geometry
from pbd.dsl.geometry_types import Pose
from pbd.dsl.objects import (
    GraspParams,
    GripperSettings,
    ObjectType,
    PlaceParams,
    PressureRange,
)
from pbd.geometry import Matrix
from pbd.teach.buttons import GRASP_KEYFRAMES, PLACE_KEYFRAMES

ALIGN_MAX_M = 0.01
"""Largest deviation snapped by the alignment (beyond it the checks decide), m."""
ALIGN_MAX_RAD = 0.15
"""Largest rotation snapped by the alignment, rad."""
REST_SNAP_M = 0.005
"""A place within this height of the target's top face is snapped onto it, m."""


@dataclass(frozen=True)
class Keyframe:
    """One captured pose: ``relative`` is object_T_tcp (grasp) or target_T_object (place)."""

    name: str
    relative: Matrix
    world_T_tcp: Matrix
    instance_id: str
    """The object (grasp keyframes) or the target (place keyframes)."""
    stamp: float
    gripper_width: float


@dataclass(frozen=True)
class PressureStats:
    """Tactile readings while the demonstration grasp held (Pa)."""

    samples: int
    min: float
    max: float
    mean: float
    force: float | None = None
    """The squeeze (N) the readings were taken at."""


def pressure_range(
    stats: PressureStats, obj: ObjectType, margin: float = 0.3, floor: float = 1000.0
) -> PressureRange:
    """The stable-closure range: observed min/max widened by ``margin``, within fragility.

    The lower bound keeps at least ``floor`` Pa (zero pressure is no closure).
    The upper bound never exceeds the object's ``max_contact_pressure``.
    Rounded to whole pascals (a diffable file).
    """
    lo = max(stats.min * (1.0 - margin), floor)
    hi = stats.max * (1.0 + margin)
    if obj.fragility is not None:
        hi = min(hi, obj.fragility.max_contact_pressure)
    return PressureRange(min=float(round(lo)), max=float(round(max(hi, lo + 1.0))))


def _pose(frame: str, m: Matrix) -> Pose:
    """File form rounded to 1 µm and 1e-6 (a diffable file; far below what is taught)."""
    p = Pose.from_matrix(frame, m).model_dump()
    p["position"] = {k: round(v, 6) + 0.0 for k, v in p["position"].items()}
    q = {k: round(v, 6) + 0.0 for k, v in p["orientation"].items()}
    p["orientation"] = q
    return Pose.model_validate(p)


def _align_pre(pre: Matrix, at: Matrix, axis: np.ndarray, name: str, notes: list[str]) -> Matrix:
    """``pre`` on the approach axis through ``at`` and with ``at``'s orientation, if close."""
    d = pre[:3, 3] - at[:3, 3]
    along = float(d @ axis)
    lateral = d - along * axis
    angle = geometry.rotation_angle(pre[:3, :3], at[:3, :3])
    off = float(np.linalg.norm(lateral))
    if off > ALIGN_MAX_M or angle > ALIGN_MAX_RAD:
        return pre
    out = np.array(at, dtype=float)
    out[:3, 3] = at[:3, 3] + along * axis
    if off > 1e-6 or angle > 1e-6:
        notes.append(
            f"{name} aligned onto the approach axis: moved {off * 1000:.1f} mm, "
            f"rotated {np.degrees(angle):.2f} deg"
        )
    return out


def _align_post(post: Matrix, at: Matrix, name: str, ref: str, notes: list[str]) -> Matrix:
    """Give the post pose the attitude of ``at`` when it is off by a small angle."""
    angle = geometry.rotation_angle(post[:3, :3], at[:3, :3])
    if not 1e-6 < angle <= ALIGN_MAX_RAD:
        return post
    post = post.copy()
    post[:3, :3] = at[:3, :3]
    notes.append(f"{name} attitude aligned with the {ref}: {np.degrees(angle):.2f} deg")
    return post


def align_grasp(pre: Matrix, at: Matrix, post: Matrix, notes: list[str]) -> tuple[Matrix, ...]:
    """Snap pre-grasp onto the grasp's approach axis (TCP z) and post-grasp's attitude."""
    axis = at[:3, 2]
    pre = _align_pre(pre, at, -axis, "pre_grasp", notes)
    return pre, at, _align_post(post, at, "post_grasp", "grasp", notes)


def align_place(
    pre: Matrix, at: Matrix, post: Matrix, target: ObjectType, notes: list[str]
) -> tuple[Matrix, ...]:
    """Rest the place on the target's top face; snap pre-place straight above it."""
    at = at.copy()
    dz = float(at[2, 3] - target.dimensions.z)
    if 1e-6 < abs(dz) <= REST_SNAP_M:
        at[2, 3] = target.dimensions.z
        notes.append(f"place rested on {target.name}'s top face: {dz * 1000:+.1f} mm")
    # the object rests flat: keep only its yaw on the target
    tilt = float(np.arccos(np.clip(at[2, 2], -1.0, 1.0)))
    if 1e-6 < tilt <= ALIGN_MAX_RAD:
        yaw = float(np.arctan2(at[1, 0], at[0, 0]))
        at[:3, :3] = geometry.axis_angle((0.0, 0.0, 1.0), yaw)
        notes.append(f"place levelled on {target.name}: {np.degrees(tilt):.2f} deg of tilt")
    pre = _align_pre(pre, at, np.array([0.0, 0.0, 1.0]), "pre_place", notes)
    return pre, at, _align_post(post, at, "post_place", "place", notes)


def grasp_params(
    keyframes: dict[str, Keyframe],
    obj: ObjectType,
    pressure: PressureStats,
    *,
    force: float,
    closing_speed: float,
    settle_time: float = 0.2,
    align: bool = True,
    notes: list[str] | None = None,
) -> GraspParams:
    """The taught grasp block (raises KeyError naming a missing keyframe)."""
    missing = [k for k in GRASP_KEYFRAMES if k not in keyframes]
    if missing:
        raise KeyError(f"missing grasp keyframe(s): {', '.join(missing)}")
    pre, at, post = (keyframes[k].relative for k in GRASP_KEYFRAMES)
    if align:
        pre, at, post = align_grasp(pre, at, post, notes if notes is not None else [])
    return GraspParams(
        pre_grasp=_pose("object", pre),
        grasp=_pose("object", at),
        post_grasp=_pose("object", post),
        gripper=GripperSettings(
            opening_width=float(keyframes["grasp"].gripper_width),
            closing_speed=float(closing_speed),
            force=float(force),
        ),
        pressure=pressure_range(pressure, obj),
        settle_time=settle_time,
    )


def place_params(
    keyframes: dict[str, Keyframe],
    target: ObjectType,
    *,
    release_width: float | None = None,
    align: bool = True,
    notes: list[str] | None = None,
) -> PlaceParams:
    """The taught placement block onto ``target``'s type."""
    missing = [k for k in PLACE_KEYFRAMES if k not in keyframes]
    if missing:
        raise KeyError(f"missing place keyframe(s): {', '.join(missing)}")
    pre, at, post = (keyframes[k].relative for k in PLACE_KEYFRAMES)
    if align:
        pre, at, post = align_place(pre, at, post, target, notes if notes is not None else [])
    return PlaceParams(
        pre_place=_pose("target", pre),
        place=_pose("target", at),
        post_place=_pose("target", post),
        release_width=release_width,
    )
