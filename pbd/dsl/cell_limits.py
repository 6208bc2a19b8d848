"""Physical limits of a cell file and the checks the cell models run with them.

A cell file that validates must build and run: the limits below are what a
real cell can have, and they keep the simulation (which renders every camera
frame and steps the controller on simulated time) away from the sizes where a
library crashes (a 1-pixel image), allocates terabytes, or works for hours (a
1e308-pixel blur). Each limit says why it is where it is; ``docs/cells.md``
lists them per field. Checks that need the robot model (joint count and limits,
frames) live in ``pbd.bt.cell_checks``, since ``pbd.dsl`` does not load robots.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Sequence
from datetime import datetime

import numpy as np

from pbd.dsl.geometry_types import Pose, Vector3

CELL_EXTENT_M = 10.0
"""Largest |x|, |y|, |z| of a world position, m: a work cell is room-sized."""
MOUNT_REACH_M = 0.5
"""Largest offset of the in-hand camera from the flange, m: it rides on the hand."""
MAX_PIXELS = 1 << 24
"""Largest image, pixels (16.8 MP): above the 12-16 MP of the largest in-hand sensors,
and a simulated frame of that size already takes seconds and a gigabyte."""
FOV_DEG = (1.0, 160.0)
"""Field of view of each image axis, degrees: a wider lens is a fisheye, which the
OpenCV pinhole model does not describe; a narrower one sees no whole tag."""
DISTORTION_TERMS = (0, 4, 5, 8, 12, 14)
"""Lengths of an OpenCV distortion vector: k1 k2 p1 p2 [k3 [k4 k5 k6 [s1 s2 s3 s4 [tx ty]]]]."""
RADIAL_MAX = 1000.0
"""Largest |k1..k6|: rational-model fits of real wide-angle lenses stay in the tens."""
TANGENTIAL_MAX = 0.1
"""Largest |p1|, |p2|, |s1..s4|: decentring and thin-prism terms of real lenses are < 0.01."""
TILT_MAX_RAD = 0.5
"""Largest |tx|, |ty|, rad: tilted (Scheimpflug) sensors tilt a few degrees."""
REGISTRATION_SPREAD_M = 0.05
"""Smallest distance between the three registration points, and of the third from
the line of the first two (as ``pbd.teach.registration`` requires when it takes them)."""
SERIAL_URL_SCHEMES = ("alt", "cp2110", "hwgrep", "loop", "rfc2217", "socket", "spy")
"""pyserial's URL handlers (``serial.urlhandler.protocol_*``): what ``pbd.devices`` opens."""
CAMERA_URL_SCHEMES = ("http", "https", "rtsp", "rtsps")
"""Network streams OpenCV's video capture opens."""


# -- positions ---------------------------------------------------------------------------
def within(limit: float, origin: str) -> Callable[[Vector3], Vector3]:
    """A check that every coordinate of a position is finite and within ``±limit`` m."""

    def check(position: Vector3) -> Vector3:
        for axis in "xyz":
            value = getattr(position, axis)
            if not abs(value) <= limit:  # NaN fails too
                raise ValueError(
                    f"position {axis} = {value:g} m is not within ±{limit:g} m of {origin}"
                )
        return position

    return check


def placed(limit: float, origin: str) -> Callable[[Pose], Pose]:
    """A check that a pose's position is within ``±limit`` m (its frame is checked with
    the names, at its own location: ``pbd.dsl.workspace``, ``pbd.bt.cell_checks``)."""
    position_within = within(limit, origin)

    def check(pose: Pose) -> Pose:
        position_within(pose.position)
        return pose

    return check


def spread_problem(points: Sequence[Vector3]) -> str | None:
    """Why three registration points do not define a frame, or None."""
    p0, p1, p2 = (p.array() for p in points)
    if min(np.linalg.norm(p1 - p0), np.linalg.norm(p2 - p0)) < REGISTRATION_SPREAD_M:
        return f"the points must be at least {REGISTRATION_SPREAD_M * 1000:.0f} mm apart"
    x = (p1 - p0) / np.linalg.norm(p1 - p0)
    if np.linalg.norm(np.cross(x, p2 - p0)) < REGISTRATION_SPREAD_M * 0.2:
        return "the three points are (nearly) on one line"
    return None


def iso_time_problem(text: str) -> str | None:
    """Why ``text`` is not an ISO 8601 date-time, or None (``Z`` accepted on Python 3.10)."""
    try:
        datetime.fromisoformat(text[:-1] + "+00:00" if text.endswith("Z") else text)
    except ValueError:
        return "expected an ISO 8601 date-time (2026-01-31T12:00:00Z)"
    return None


# -- the camera --------------------------------------------------------------------------
def fov_problem(axis: str, pixels: int, focal: float) -> str | None:
    """Why ``pixels`` at focal length ``focal`` (both pixels) is not a pinhole camera's view."""
    fov = math.degrees(2.0 * math.atan(pixels / (2.0 * focal)))
    lo, hi = FOV_DEG
    if lo <= fov <= hi:
        return None
    shortest, longest = (pixels / (2.0 * math.tan(math.radians(a / 2.0))) for a in (hi, lo))
    return (
        f"{pixels} px at f{axis} = {focal:g} px is a {fov:.3g} deg field of view; a pinhole "
        f"camera has {lo:g} to {hi:g} deg (f{axis} {shortest:.4g} to {longest:.4g} px)"
    )


def distortion_problem(coeffs: Sequence[float]) -> str | None:
    """Why ``coeffs`` is not an OpenCV distortion vector of a real lens (per term), or None."""
    if len(coeffs) not in DISTORTION_TERMS:
        counts = ", ".join(str(n) for n in DISTORTION_TERMS)
        return f"an OpenCV distortion vector has {counts} terms, found {len(coeffs)}"
    for i, c in enumerate(coeffs):
        name, bound = _term(i)
        if not abs(c) <= bound:
            return f"{name} = {c:g} is not within ±{bound:g}"
    return None


def _term(i: int) -> tuple[str, float]:
    names = ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4", "tx", "ty")
    if names[i].startswith("k"):
        return names[i], RADIAL_MAX
    return names[i], TILT_MAX_RAD if names[i].startswith("t") else TANGENTIAL_MAX


def corner_radius(width: int, height: int, fx: float, fy: float, cx: float, cy: float) -> float:
    """The farthest image corner's normalised distance from the principal point."""
    corners = [(u, v) for u in (-0.5, width - 0.5) for v in (-0.5, height - 0.5)]
    return max(math.hypot((u - cx) / fx, (v - cy) / fy) for u, v in corners)


def lens_cover_problem(coeffs: Sequence[float], corner_radius: float) -> str | None:
    """Why the radial model does not map rays one-to-one onto the whole image, or None.

    ``corner_radius`` is the farthest image corner's normalised distance from the
    principal point. The distorted radius ``r_d(r) = r (1 + k1 r² + k2 r⁴ + k3 r⁶) /
    (1 + k4 r² + k5 r⁴ + k6 r⁶)`` must rise monotonically from the axis until it
    reaches that corner, within the widest pinhole view (``FOV_DEG``): otherwise the
    lens folds the image over itself (two rays on one pixel), which no lens does,
    and undistorting (what the simulated camera does per pixel) has no answer.
    """
    if not coeffs or not any(coeffs):
        return None
    k = [0.0] * 8
    k[: min(len(coeffs), 8)] = coeffs[:8]
    k1, k2, _, _, k3, k4, k5, k6 = k
    r_edge = math.tan(math.radians(FOV_DEG[1] / 2.0))
    r = np.linspace(0.0, r_edge, 4097)
    r2 = r * r
    num = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    den = 1.0 + r2 * (k4 + r2 * (k5 + r2 * k6))
    with np.errstate(all="ignore"):
        rd = r * num / den
        rising = (den > 0.0) & np.isfinite(rd) & (np.diff(rd, prepend=-1.0) > 0.0)
    reach = np.nonzero(~rising)[0]
    usable = rd[: reach[0]] if reach.size else rd
    if usable.size and usable.max() >= corner_radius:
        return None
    return (
        "the radial distortion folds back before it reaches the image corners (a real "
        "lens maps rays one-to-one onto the image; fisheyes need a fisheye model)"
    )


# -- device URLs -------------------------------------------------------------------------
def device_url_problem(url: str) -> str | None:
    """Why ``pbd.devices`` cannot open ``url`` (via pyserial's ``serial_for_url``), or None.

    Only the form is checked: the device need not be plugged in to validate a cell.
    """
    if "://" not in url:
        if url.startswith("/") and len(url) > 1:
            return None
        return f"expected an absolute device path (e.g. /dev/{url.strip('/') or 'ttyACM0'})"
    scheme, rest = url.split("://", 1)
    if scheme not in SERIAL_URL_SCHEMES:
        return f"unknown URL scheme {scheme!r}; the device layer opens {_serial_forms()}"
    if scheme in ("socket", "rfc2217"):
        return _host_port_problem(scheme, rest)
    if scheme == "loop":
        return None if rest == "" or rest.startswith("?") else "loop:// takes only ?options"
    return None if rest.split("?")[0] else f"{scheme}:// needs a port or pattern after it"


REALSENSE = "realsense://"


def camera_device_problem(device: str) -> str | None:
    """Why OpenCV's video capture cannot open ``device``, or None (form only)."""
    if re.fullmatch(r"[0-9]{1,3}", device) or (device.startswith("/") and len(device) > 1):
        return None
    if device.startswith(REALSENSE):
        rest = device[len(REALSENSE) :]
        if re.fullmatch(r"[A-Za-z0-9_-]*", rest) or (rest.startswith("/") and len(rest) > 1):
            return None
        return (
            f"expected {REALSENSE}SERIAL, {REALSENSE} (the first one connected) or "
            f"{REALSENSE}/path/to/recording.db3"
        )
    scheme, sep, rest = device.partition("://")
    if sep and scheme in CAMERA_URL_SCHEMES and rest.split("/")[0]:
        return None
    streams = ", ".join(f"{s}://HOST/..." for s in CAMERA_URL_SCHEMES)
    return (
        f"expected a video device index (0..999), an absolute path (/dev/video0), {streams} "
        f"or {REALSENSE}SERIAL"
    )


def _serial_forms() -> str:
    return "device paths (/dev/...) and " + ", ".join(f"{s}://" for s in SERIAL_URL_SCHEMES)


def _host_port_problem(scheme: str, rest: str) -> str | None:
    match = re.fullmatch(r"(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9._-]+):([0-9]{1,5})(\?.*)?", rest)
    if match is None:
        return f"expected {scheme}://HOST:PORT[?options]"
    if not 1 <= int(match.group(2)) <= 65535:
        return f"port {int(match.group(2))} is not in 1..65535"
    return None
