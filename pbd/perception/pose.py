"""Tag and object poses from tag corners: IPPE, the two-solution ambiguity, fusion.

A small square seen from afar has two poses that explain its four corners almost
equally well (mirror images about the line of sight). ``SOLVEPNP_IPPE_SQUARE``
returns both; :func:`choose_candidate` picks one by a cost that adds, to the
reprojection-error difference, what the scene already knows:

* the **prior** — the pose the scene memory predicts for this tag (last known
  object pose seen through the current camera pose);
* the **table plane** — an upright object's tag normal makes a known angle with the
  world's up axis (0 for a tag on the top face, 90° on a side face).

Several tags on one object are then fused by one Levenberg-Marquardt refinement of
the object pose over all their corners (non-coplanar tags remove the ambiguity).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numba import njit

from pbd.geometry import Matrix, rotation_angle, transform
from pbd.perception.camera import CameraModel
from pbd.spd import solve_spd

SIGMA_PX = 0.3  # corner noise the candidate choice's reprojection term is scaled by
SIGMA_PRIOR_RAD = 0.15
SIGMA_PLANE_RAD = 0.15
SIGMA_CORNER_PX = 0.05  # refitted corner noise, for the fusion's MAP weights
SIGMA_UPRIGHT_RAD = 0.002
"""How level a table, how flat a base, how well the camera knows up (0.11°): a calibrated
cell's (the shop-floor preset's camera mount 2 mrad, base 1 mrad). A near tag seen square
on measures its own tilt no better (0.1 px of corner error on a 109 px tag at 0.2 m tilts
it 0.4°, which moves a 35 mm part's base 0.25 mm): at 5 mrad that tilt passed into the
grasp, and the sorting example's placements over 12 sim seeds (``pbd certify
examples/sort_parts.json --cell examples/cells/sim_sorting.json --preset nominal
--trials 12``) came to rest 0.28 mm off in truth at their 95th percentile, at 2 mrad
0.13 mm."""
SIGMA_REST_M = 0.001  # the surface's height as the arm's frame knows it (base calibration)


@dataclass(frozen=True)
class PoseCandidate:
    """One IPPE solution for one tag."""

    cam_T_tag: Matrix
    rms_px: float


def square_points(size_m: float) -> np.ndarray:
    """Tag corners TL, TR, BR, BL in the tag frame (x right, y up, z out of the face)."""
    h = size_m / 2.0
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


def _to_matrix(rvec: np.ndarray, tvec: np.ndarray) -> Matrix:
    return transform(cv2.Rodrigues(np.asarray(rvec, dtype=float))[0], np.ravel(tvec))


def tag_candidates(
    corners_px: np.ndarray, size_m: float, camera: CameraModel
) -> list[PoseCandidate]:
    """Both IPPE-square poses of one tag, best reprojection error first."""
    obj = square_points(size_m)
    img = np.asarray(corners_px, dtype=float).reshape(4, 1, 2)
    n, rvecs, tvecs, errs = cv2.solvePnPGeneric(
        obj, img, camera.matrix, camera.dist_coeffs, flags=cv2.SOLVEPNP_IPPE_SQUARE
    )
    out = [
        PoseCandidate(_to_matrix(rvecs[i], tvecs[i]), float(np.ravel(errs)[i])) for i in range(n)
    ]
    return sorted(out, key=lambda c: c.rms_px)


def tilt_error(cam_T_tag: Matrix, up_cam: np.ndarray, expected_cos: float) -> float:
    """Angle (rad) between the tag normal's actual and expected angle to world up."""
    actual = min(max(float(cam_T_tag[:3, 2] @ up_cam), -1.0), 1.0)
    return abs(math.acos(actual) - math.acos(min(max(expected_cos, -1.0), 1.0)))


def choose_candidate(
    candidates: Sequence[PoseCandidate],
    *,
    prior_cam_T_tag: Matrix | None = None,
    up_cam: np.ndarray | None = None,
    expected_up_cos: float | None = None,
) -> tuple[int, float]:
    """Index of the most plausible candidate and its margin (cost gap to the other, ≥ 0)."""
    if len(candidates) == 1:
        return 0, float("inf")
    costs = []
    best_rms = min(c.rms_px for c in candidates)
    for cand in candidates:
        cost = (cand.rms_px**2 - best_rms**2) / SIGMA_PX**2
        if prior_cam_T_tag is not None:
            angle = rotation_angle(cand.cam_T_tag[:3, :3], prior_cam_T_tag[:3, :3])
            cost += (angle / SIGMA_PRIOR_RAD) ** 2
        if up_cam is not None and expected_up_cos is not None:
            cost += (tilt_error(cand.cam_T_tag, up_cam, expected_up_cos) / SIGMA_PLANE_RAD) ** 2
        costs.append(cost)
    order = np.argsort(costs)
    return int(order[0]), float(costs[order[1]] - costs[order[0]])


def refine_object_poses(
    seeds: Sequence[Matrix],
    object_points: Sequence[np.ndarray],
    image_points: Sequence[np.ndarray],
    camera: CameraModel,
    *,
    up_cam: np.ndarray | None = None,
    upright: Sequence[bool] | None = None,
    levels: Sequence[float | None] | None = None,
    sigma_px: float = SIGMA_CORNER_PX,
    sigma_up_rad: float = SIGMA_UPRIGHT_RAD,
    sigma_rest_m: float = SIGMA_REST_M,
    iterations: int = 6,
) -> list[tuple[Matrix, float]]:
    """Maximum-a-posteriori pose of every object in one image over all its tags' corners
    (the fusion step).

    Per object, minimises the corners' reprojection error (``sigma_px``) by
    Levenberg-Marquardt from its ``seeds`` pose and, given ``up_cam`` (world up in the
    camera frame) for an object standing on the table (``upright``, default all), the
    deviation of the object's z axis from up (``sigma_up_rad``): the table plane then fixes
    the tilt that a small, far tag measures poorly, leaving yaw and position to the pixels.
    Given ``levels`` (with ``up_cam``), an object whose level is not None rests on a
    surface known to lie there: its origin's height along ``up_cam`` (``up_cam · t``,
    camera frame) is held to it within ``sigma_rest_m``, which fixes the depth that the
    pixels measure worst (a 40 mm tag at 0.7 m: ±1-2 mm) and, through the line of sight,
    the position with it.
    Distortion is removed from the corners once, so the fit projects through the ideal
    pinhole. Returns per object the refined ``cam_T_object`` and the RMS reprojection
    error (px).
    """
    if not seeds:
        return []
    objs = [np.asarray(o, dtype=float).reshape(-1, 3) for o in object_points]
    counts = np.array([len(o) for o in objs])
    weight = (
        np.zeros(len(objs))
        if up_cam is None
        else (np.ones(len(objs)) if upright is None else np.asarray(upright, dtype=float))
    )
    rested = [None] * len(objs) if levels is None or up_cam is None else list(levels)
    level = np.array([0.0 if v is None else v for v in rested])
    level_weight = np.array([0.0 if v is None else 1.0 / sigma_rest_m for v in rested])
    rot = np.array([np.asarray(s_, dtype=float)[:3, :3] for s_ in seeds])
    t = np.array([np.asarray(s_, dtype=float)[:3, 3] for s_ in seeds])
    rms = _fuse(
        np.vstack(objs),
        camera.undistort_pixels(
            np.vstack([np.asarray(i, dtype=float).reshape(-1, 2) for i in image_points])
        ),
        np.concatenate(([0], np.cumsum(counts))),
        np.zeros(3) if up_cam is None else np.ascontiguousarray(up_cam, dtype=float),
        weight / sigma_up_rad,
        level,
        level_weight,
        np.array([camera.fx, camera.fy, camera.cx, camera.cy]),
        sigma_px,
        rot,
        t,
        iterations,
    )
    return [(transform(rot[k], t[k]), float(rms[k])) for k in range(len(seeds))]


@njit(cache=True)
def _fuse(
    obj: np.ndarray,
    img: np.ndarray,
    bounds: np.ndarray,
    up: np.ndarray,
    tilt_weight: np.ndarray,
    level: np.ndarray,
    level_weight: np.ndarray,
    intrinsics: np.ndarray,
    sigma_px: float,
    rot: np.ndarray,
    t: np.ndarray,
    iterations: int,
) -> np.ndarray:
    """Levenberg-Marquardt per object (points ``bounds[k]:bounds[k + 1]``), updating
    ``rot`` and ``t`` in place by R <- exp(w) R, t += dt; returns the RMS error (px).

    Written as scalar loops, and accepting a step by swapping buffers: numba compiles
    these in about a second, where small-array expressions (``a[:] = b``, ``@``) took it
    many."""
    n_objects = len(bounds) - 1
    rms = np.empty(n_objects)
    damped, rhs = np.empty((6, 6)), np.empty(6)
    for k in range(n_objects):
        lo, hi = bounds[k], bounds[k + 1]
        r_k, r_new = rot[k].copy(), np.empty((3, 3))
        t_k, t_new = t[k].copy(), np.empty(3)
        jtj, jtj_new = np.empty((6, 6)), np.empty((6, 6))
        jtr, jtr_new = np.empty(6), np.empty(6)
        cost = _normal_equations(
            obj[lo:hi], img[lo:hi], up, tilt_weight[k], level[k], level_weight[k], intrinsics,
            sigma_px, r_k, t_k, jtj, jtr,
        )  # fmt: skip
        lam = 1e-3
        for _ in range(iterations):
            for i in range(6):
                for j in range(6):
                    damped[i, j] = jtj[i, j]
                damped[i, i] += lam * (jtj[i, i] + 1e-12)
                rhs[i] = -jtr[i]
            step = solve_spd(damped, rhs)
            _rotate(step[0], step[1], step[2], r_k, r_new)
            for i in range(3):
                t_new[i] = t_k[i] + step[3 + i]
            cost_new = _normal_equations(
                obj[lo:hi],
                img[lo:hi],
                up,
                tilt_weight[k],
                level[k],
                level_weight[k],
                intrinsics,
                sigma_px,
                r_new,
                t_new,
                jtj_new,
                jtr_new,
            )
            if cost_new < cost:
                largest = 0.0
                for i in range(6):
                    largest = max(largest, abs(step[i]))
                done = largest < 1e-7 or cost - cost_new < 1e-6 * cost
                r_k, r_new, t_k, t_new = r_new, r_k, t_new, t_k
                jtj, jtj_new, jtr, jtr_new = jtj_new, jtj, jtr_new, jtr
                cost = cost_new
                lam = max(lam / 10.0, 1e-9)
                if done:
                    break
            else:
                lam *= 10.0
        for i in range(3):
            t[k, i] = t_k[i]
            for j in range(3):
                rot[k, i, j] = r_k[i, j]
        rms[k] = math.sqrt(_pixel_cost(obj[lo:hi], img[lo:hi], intrinsics, r_k, t_k) / (hi - lo))
    return rms


@njit(cache=True)
def _normal_equations(
    obj: np.ndarray,
    img: np.ndarray,
    up: np.ndarray,
    tilt_weight: float,
    level: float,
    level_weight: float,
    intrinsics: np.ndarray,
    sigma_px: float,
    rot: np.ndarray,
    t: np.ndarray,
    jtj: np.ndarray,
    jtr: np.ndarray,
) -> float:
    """Fill ``jtj`` (6x6) and ``jtr`` (6) in (w, dt) for one object; return its cost.

    Residuals: each corner's pinhole reprojection error over ``sigma_px``, for an
    upright object ``(z x up) * tilt_weight``, and for a resting one
    ``(up · t - level) * level_weight``."""
    fx, fy, cx, cy = intrinsics[0], intrinsics[1], intrinsics[2], intrinsics[3]
    jtj[:] = 0.0
    jtr[:] = 0.0
    rp, dp, jac = np.empty(3), np.empty(3), np.empty(6)
    cost = 0.0
    for n in range(len(obj)):
        for i in range(3):
            rp[i] = rot[i, 0] * obj[n, 0] + rot[i, 1] * obj[n, 1] + rot[i, 2] * obj[n, 2]
        x, y, z = rp[0] + t[0], rp[1] + t[1], rp[2] + t[2]
        for row in range(2):
            f, centre, num = (fx, cx, x) if row == 0 else (fy, cy, y)
            res = (f * num / z + centre - img[n, row]) / sigma_px
            dp[:] = 0.0  # d pixel / d camera point
            dp[row] = f / z / sigma_px
            dp[2] = -f * num / (z * z) / sigma_px
            # d p_cam / d w = -[R p]x, so the rotation part is (R p) x dp.
            jac[0] = rp[1] * dp[2] - rp[2] * dp[1]
            jac[1] = rp[2] * dp[0] - rp[0] * dp[2]
            jac[2] = rp[0] * dp[1] - rp[1] * dp[0]
            jac[3], jac[4], jac[5] = dp[0], dp[1], dp[2]
            cost += res * res
            for i in range(6):
                jtr[i] += jac[i] * res
                for j in range(6):
                    jtj[i, j] += jac[i] * jac[j]
    if tilt_weight > 0.0:
        # r = z x up; with z <- z + w x z, column c of dr/dw is (e_c x z) x up.
        z0, z1, z2 = rot[0, 2], rot[1, 2], rot[2, 2]
        r_tilt = np.empty(3)
        r_tilt[0] = (z1 * up[2] - z2 * up[1]) * tilt_weight
        r_tilt[1] = (z2 * up[0] - z0 * up[2]) * tilt_weight
        r_tilt[2] = (z0 * up[1] - z1 * up[0]) * tilt_weight
        j_tilt = np.empty((3, 3))
        for c in range(3):
            ez = np.zeros(3)  # e_c x z
            ez[(c + 1) % 3] = -rot[(c + 2) % 3, 2]
            ez[(c + 2) % 3] = rot[(c + 1) % 3, 2]
            j_tilt[0, c] = (ez[1] * up[2] - ez[2] * up[1]) * tilt_weight
            j_tilt[1, c] = (ez[2] * up[0] - ez[0] * up[2]) * tilt_weight
            j_tilt[2, c] = (ez[0] * up[1] - ez[1] * up[0]) * tilt_weight
        for row in range(3):
            cost += r_tilt[row] * r_tilt[row]
            for i in range(3):
                jtr[i] += j_tilt[row, i] * r_tilt[row]
                for j in range(3):
                    jtj[i, j] += j_tilt[row, i] * j_tilt[row, j]
    if level_weight > 0.0:
        r_level = (up[0] * t[0] + up[1] * t[1] + up[2] * t[2] - level) * level_weight
        cost += r_level * r_level
        for i in range(3):
            jtr[3 + i] += up[i] * level_weight * r_level
            for j in range(3):
                jtj[3 + i, 3 + j] += up[i] * up[j] * level_weight * level_weight
    return cost


@njit(cache=True)
def _pixel_cost(
    obj: np.ndarray, img: np.ndarray, intrinsics: np.ndarray, rot: np.ndarray, t: np.ndarray
) -> float:
    """Sum of squared reprojection errors (px²) of one object's corners."""
    total = 0.0
    for n in range(len(obj)):
        p = np.empty(3)
        for i in range(3):
            p[i] = rot[i, 0] * obj[n, 0] + rot[i, 1] * obj[n, 1] + rot[i, 2] * obj[n, 2] + t[i]
        du = intrinsics[0] * p[0] / p[2] + intrinsics[2] - img[n, 0]
        dv = intrinsics[1] * p[1] / p[2] + intrinsics[3] - img[n, 1]
        total += du * du + dv * dv
    return total


@njit(cache=True)
def _rotate(wx: float, wy: float, wz: float, rot: np.ndarray, out: np.ndarray) -> None:
    """``out = exp([w]x) rot``: Rodrigues, ``exp = c I + s [a]x + (1 - c) a aᵀ``."""
    angle = math.sqrt(wx * wx + wy * wy + wz * wz)
    x, y, z = (wx / angle, wy / angle, wz / angle) if angle > 1e-12 else (0.0, 0.0, 0.0)
    s, c = math.sin(angle), math.cos(angle)
    k = 1.0 - c
    e = np.empty((3, 3))
    e[0, 0], e[0, 1], e[0, 2] = c + k * x * x, k * x * y - s * z, k * x * z + s * y
    e[1, 0], e[1, 1], e[1, 2] = k * y * x + s * z, c + k * y * y, k * y * z - s * x
    e[2, 0], e[2, 1], e[2, 2] = k * z * x - s * y, k * z * y + s * x, c + k * z * z
    for i in range(3):
        for j in range(3):
            out[i, j] = e[i, 0] * rot[0, j] + e[i, 1] * rot[1, j] + e[i, 2] * rot[2, j]
