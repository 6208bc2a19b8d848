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

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from pbd.geometry import Matrix, rotation_angle, transform
from pbd.perception.camera import CameraModel

SIGMA_PX = 0.3  # corner noise the candidate choice's reprojection term is scaled by
SIGMA_PRIOR_RAD = 0.15
SIGMA_PLANE_RAD = 0.15
SIGMA_CORNER_PX = 0.05  # refitted corner noise, for the fusion's MAP weights
SIGMA_UPRIGHT_RAD = 0.02  # how level a table and how flat an object's base are (~1.1°)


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


def tag_candidates(corners_px: np.ndarray, size_m: float, camera: CameraModel
                   ) -> list[PoseCandidate]:
    """Both IPPE-square poses of one tag, best reprojection error first."""
    obj = square_points(size_m)
    img = np.asarray(corners_px, dtype=float).reshape(4, 1, 2)
    n, rvecs, tvecs, errs = cv2.solvePnPGeneric(
        obj, img, camera.matrix, camera.dist_coeffs, flags=cv2.SOLVEPNP_IPPE_SQUARE
    )
    out = [PoseCandidate(_to_matrix(rvecs[i], tvecs[i]), float(np.ravel(errs)[i]))
           for i in range(n)]
    return sorted(out, key=lambda c: c.rms_px)


def tilt_error(cam_T_tag: Matrix, up_cam: np.ndarray, expected_cos: float) -> float:
    """Angle (rad) between the tag normal's actual and expected angle to world up."""
    actual = float(np.clip(cam_T_tag[:3, 2] @ up_cam, -1.0, 1.0))
    return abs(np.arccos(actual) - np.arccos(np.clip(expected_cos, -1.0, 1.0)))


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


def refine_object_pose(
    cam_T_object: Matrix,
    object_points: np.ndarray,
    image_points: np.ndarray,
    camera: CameraModel,
    *,
    up_cam: np.ndarray | None = None,
    sigma_px: float = SIGMA_CORNER_PX,
    sigma_up_rad: float = SIGMA_UPRIGHT_RAD,
    iterations: int = 6,
) -> tuple[Matrix, float]:
    """Maximum-a-posteriori object pose over all its tags' corners (the fusion step).

    Minimises the corners' reprojection error (``sigma_px``) by Levenberg-Marquardt and,
    given ``up_cam`` (world up in the camera frame) for an object standing on the table,
    the deviation of the object's z axis from up (``sigma_up_rad``): the table plane then
    fixes the tilt that a small, far tag measures poorly, leaving yaw and position to the
    pixels. Returns the refined ``cam_T_object`` and the RMS reprojection error (px).
    """
    obj = np.asarray(object_points, dtype=float).reshape(-1, 3)
    img = np.asarray(image_points, dtype=float).reshape(-1, 2)
    up = None if up_cam is None else np.asarray(up_cam, dtype=float)
    zero = np.zeros(3)

    def residuals(rot: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residuals and their Jacobian in (w, dt), for the update R <- exp(w) R, t += dt."""
        rotated = obj @ rot.T
        p_cam = rotated + t
        proj, jac = cv2.projectPoints(p_cam.reshape(-1, 1, 3), zero, zero, camera.matrix,
                                      camera.dist_coeffs)
        d_px = jac[:, 3:6].reshape(-1, 2, 3) / sigma_px  # d pixel / d camera point
        # d p_cam / d w = -[R p]x  (left perturbation)
        d_w = np.einsum("nij,njk->nik", d_px, -_skew_rows(rotated)).reshape(-1, 3)
        r = ((proj.reshape(-1, 2) - img) / sigma_px).ravel()
        j = np.hstack((d_w, d_px.reshape(-1, 3)))
        if up is None:
            return r, j
        z = rot[:, 2]
        tilt = np.array([z[1] * up[2] - z[2] * up[1], z[2] * up[0] - z[0] * up[2],
                         z[0] * up[1] - z[1] * up[0]]) / sigma_up_rad
        j_tilt = _skew(up) @ _skew(z) / sigma_up_rad  # d (z x up) / d w
        return np.concatenate((r, tilt)), np.vstack((j, np.hstack((j_tilt, np.zeros((3, 3))))))

    rot = np.asarray(cam_T_object[:3, :3], dtype=float)
    t = np.asarray(cam_T_object[:3, 3], dtype=float).copy()
    lam = 1e-3
    r, j = residuals(rot, t)
    cost = float(r @ r)
    for _ in range(iterations):
        jtj = j.T @ j
        step = np.linalg.solve(jtj + lam * np.diag(np.diag(jtj) + 1e-12), -j.T @ r)
        rot_new = cv2.Rodrigues(step[:3])[0] @ rot
        r_new, j_new = residuals(rot_new, t + step[3:])
        cost_new = float(r_new @ r_new)
        if cost_new < cost:
            done = np.abs(step).max() < 1e-7 or cost - cost_new < 1e-6 * cost
            rot, t, r, j, cost = rot_new, t + step[3:], r_new, j_new, cost_new
            lam = max(lam / 10.0, 1e-9)
            if done:
                break
        else:
            lam *= 10.0
    pose = transform(rot, t)
    n = len(obj)
    rms = float(np.sqrt(np.mean(np.sum(r[:2 * n].reshape(-1, 2) ** 2, axis=1)))) * sigma_px
    return pose, rms


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _skew_rows(p: np.ndarray) -> np.ndarray:
    """Skew matrices (N, 3, 3) of the rows of ``p``."""
    out = np.zeros((len(p), 3, 3))
    out[:, 0, 1], out[:, 0, 2] = -p[:, 2], p[:, 1]
    out[:, 1, 0], out[:, 1, 2] = p[:, 2], -p[:, 0]
    out[:, 2, 0], out[:, 2, 1] = -p[:, 1], p[:, 0]
    return out
