"""The grasp and place frame rules: taught frames must make a sensible motion.

Grasp poses are ``object_T_tcp``; the approach axis is the TCP's z axis and
the fingers close along its y axis. Place poses are ``target_T_object`` of
the held object; the object descends along the target's -z axis.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from pbd import geometry
from pbd.dsl.objects import GraspParams, ObjectType, PlaceParams
from pbd.dsl.rules import FrameRules

Report = Callable[[str, str, str, str], None]
"""``report(severity, code, message, pointer_suffix)``"""


def extent_along(obj: ObjectType, axis: np.ndarray) -> float:
    """Width of the object's bounding box along a unit axis of its frame."""
    half = np.array([obj.dimensions.x, obj.dimensions.y, obj.dimensions.z]) / 2.0
    return float(2.0 * np.abs(axis) @ half)


def _check_frames(poses: dict[str, object], expected: str, report: Report) -> bool:
    ok = True
    for key, pose in poses.items():
        if pose.frame != expected:  # type: ignore[attr-defined]
            report(
                "error",
                "frame",
                f"{key} must be written in the {expected!r} frame, found {pose.frame!r}",  # type: ignore[attr-defined]
                f"/{key}/frame",
            )
            ok = False
    return ok


def _check_approach(
    pre: np.ndarray,
    at: np.ndarray,
    axis: np.ndarray,
    names: tuple[str, str],
    rules: FrameRules,
    report: Report,
) -> None:
    """``pre`` must sit behind ``at`` on ``axis`` at a bounded standoff, same orientation."""
    pre_name, at_name = names
    d = at[:3, 3] - pre[:3, 3]
    standoff = float(d @ axis)
    lateral = float(np.linalg.norm(d - standoff * axis))
    if lateral > rules.axis_tolerance:
        report(
            "error",
            f"{pre_name.replace('_', '-')}-axis",
            f"{pre_name} is {lateral * 1000:.1f} mm off the approach axis of {at_name}; "
            f"expected at most {rules.axis_tolerance * 1000:.1f} mm",
            f"/{pre_name}/position",
        )
    if not rules.standoff_min <= standoff <= rules.standoff_max:
        report(
            "error",
            f"{pre_name.replace('_', '-')}-standoff",
            f"{pre_name} stands {standoff * 1000:.1f} mm before {at_name} along the approach; "
            f"expected {rules.standoff_min * 1000:.0f} to {rules.standoff_max * 1000:.0f} mm",
            f"/{pre_name}/position",
        )
    angle = geometry.rotation_angle(pre[:3, :3], at[:3, :3])
    if angle > rules.orientation_tolerance:
        report(
            "error",
            f"{pre_name.replace('_', '-')}-orientation",
            f"{pre_name} is rotated {np.degrees(angle):.2f} deg from {at_name}; "
            f"expected at most {np.degrees(rules.orientation_tolerance):.2f} deg",
            f"/{pre_name}/orientation",
        )


def _check_retreat(
    post: np.ndarray,
    at: np.ndarray,
    directions: list[np.ndarray],
    name: str,
    rules: FrameRules,
    report: Report,
) -> None:
    e = post[:3, 3] - at[:3, 3]
    retreat = max(float(e @ d) for d in directions)
    if retreat < rules.retreat_min:
        report(
            "error",
            f"{name.replace('_', '-')}-retreat",
            f"{name} retreats {retreat * 1000:.1f} mm from the object; expected at least "
            f"{rules.retreat_min * 1000:.1f} mm back along the approach or upwards",
            f"/{name}/position",
        )


def check_grasp(obj: ObjectType, grasp: GraspParams, rules: FrameRules, report: Report) -> None:
    """Every rule of a taught grasp; pointers are relative to the grasp block."""
    poses = {"pre_grasp": grasp.pre_grasp, "grasp": grasp.grasp, "post_grasp": grasp.post_grasp}
    if not _check_frames(poses, "object", report):
        return
    pre, g, post = (p.matrix() for p in poses.values())
    approach = g[:3, 2]
    _check_approach(pre, g, approach, ("pre_grasp", "grasp"), rules, report)
    _check_retreat(post, g, [-approach, np.array([0.0, 0.0, 1.0])], "post_grasp", rules, report)
    width = extent_along(obj, g[:3, 1])
    opening = grasp.gripper.opening_width
    if opening < width + rules.width_clearance:
        report(
            "error",
            "opening-width",
            f"opening width {opening * 1000:.1f} mm does not clear the object "
            f"({width * 1000:.1f} mm across the fingers + {rules.width_clearance * 1000:.1f} mm)",
            "/gripper/opening_width",
        )
    if opening > rules.gripper_max_width:
        report(
            "error",
            "opening-width",
            f"opening width {opening * 1000:.1f} mm exceeds the gripper's "
            f"{rules.gripper_max_width * 1000:.1f} mm",
            "/gripper/opening_width",
        )
    p = grasp.pressure
    if p.min >= p.max:
        report(
            "error",
            "pressure-range",
            f"pressure range is not ordered: min {p.min:g} Pa >= max {p.max:g} Pa",
            "/pressure",
        )
    if obj.fragility is None:
        report(
            "warning",
            "no-fragility",
            "object has no fragility: the pressure range cannot be checked against it",
            "/pressure",
        )
    elif p.max > obj.fragility.max_contact_pressure:
        report(
            "error",
            "pressure-fragility",
            f"pressure max {p.max:g} Pa exceeds the object's maximum contact pressure "
            f"{obj.fragility.max_contact_pressure:g} Pa",
            "/pressure/max",
        )


def check_place(obj: ObjectType, place: PlaceParams, rules: FrameRules, report: Report) -> None:
    """Every rule of a taught placement; pointers are relative to the place block."""
    poses = {"pre_place": place.pre_place, "place": place.place, "post_place": place.post_place}
    if not _check_frames(poses, "target", report):
        return
    pre, at, post = (p.matrix() for p in poses.values())
    down = np.array([0.0, 0.0, -1.0])
    _check_approach(pre, at, down, ("pre_place", "place"), rules, report)
    directions = [-down]
    if obj.grasp is not None:
        tcp_approach = at[:3, :3] @ obj.grasp.grasp.matrix()[:3, 2]
        directions.append(-tcp_approach)
    _check_retreat(post, at, directions, "post_place", rules, report)
    if place.release_width is not None and obj.grasp is not None:
        width = extent_along(obj, obj.grasp.grasp.matrix()[:3, 1])
        if place.release_width < width + rules.width_clearance:
            report(
                "error",
                "release-width",
                f"release width {place.release_width * 1000:.1f} mm does not free the object "
                f"({width * 1000:.1f} mm across the fingers)",
                "/release_width",
            )
        if place.release_width > rules.gripper_max_width:
            report(
                "error",
                "release-width",
                f"release width {place.release_width * 1000:.1f} mm exceeds the gripper's "
                f"{rules.gripper_max_width * 1000:.1f} mm",
                "/release_width",
            )
