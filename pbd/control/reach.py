"""Position IK for reachability checks: iterated box-constrained QP steps.

Each iteration solves, with DAQP,

    min  |J dq - e|_W^2 + lambda |dq|^2
    s.t. q_min - q <= dq <= q_max - q,   |dq| <= max_step

(Levenberg-Marquardt with ``lambda = E(q) + lambda_0``, Sugihara 2011, so it
converges fast near the solution and stays tame far from it). Unlike the
1 kHz :class:`~pbd.control.ik.DifferentialIK`, which scales the twist to keep
its direction, this step slides along joint limits, which is what an offline
solver wants. Every iterate is inside the limits. If an attempt stalls it
restarts from a random configuration drawn from an injectable generator
(deterministic by default).
"""

from __future__ import annotations

from dataclasses import dataclass

import daqp
import numpy as np
from numpy.typing import NDArray

from pbd.control.pid import pose_error
from pbd.control.robot import RobotModel
from pbd.geometry import Matrix

Vector = NDArray[np.float64]

_ROTATION_WEIGHT = 0.3  # m per rad in the least-squares error (0.3 m lever arm)


@dataclass(frozen=True)
class IKResult:
    """Outcome of :func:`solve_ik` (errors in m and rad)."""

    q: Vector
    success: bool
    position_error: float
    rotation_error: float
    iterations: int


def solve_ik(
    model: RobotModel,
    target_pose: Matrix,
    q0: Vector | None = None,
    *,
    position_tolerance: float = 1e-4,
    rotation_tolerance: float = 1e-3,
    max_iterations: int = 200,
    restarts: int = 10,
    max_step: float = 0.3,
    rng: np.random.Generator | None = None,
) -> IKResult:
    """Joint configuration putting the TCP at ``target_pose`` (base frame).

    Starts at ``q0`` (default: the model's home), then at up to ``restarts``
    random configurations; the damped steps keep the answer near the start
    where the arm is redundant. Returns the best configuration found;
    ``success`` says whether it meets both tolerances.
    """
    target = np.asarray(target_pose, dtype=float)
    if target.shape != (4, 4):
        raise ValueError("target_pose must be a 4x4 homogeneous matrix")
    rng = rng if rng is not None else np.random.default_rng(0)
    if q0 is None:
        start = model.home.copy()
    else:
        start = np.clip(np.asarray(q0, dtype=float), model.q_min, model.q_max)
    best: IKResult | None = None
    total = 0
    for attempt in range(restarts + 1):
        seed = start if attempt == 0 else rng.uniform(model.q_min, model.q_max)
        result = _descend(
            model,
            target,
            seed,
            max_iterations,
            max_step,
            position_tolerance,
            rotation_tolerance,
        )
        total += result.iterations
        if best is None or _cost(result) < _cost(best):
            best = result
        if result.success:
            break
    assert best is not None
    return IKResult(best.q, best.success, best.position_error, best.rotation_error, total)


def _cost(r: IKResult) -> float:
    return r.position_error + _ROTATION_WEIGHT * r.rotation_error


def _descend(
    model: RobotModel,
    target: Matrix,
    q: Vector,
    max_iterations: int,
    max_step: float,
    pos_tol: float,
    rot_tol: float,
) -> IKResult:
    """One attempt; stops on success or when the error stops shrinking."""
    n = model.nq
    q = q.copy()
    w = np.array([1.0, 1.0, 1.0] + [_ROTATION_WEIGHT**2] * 3)
    no_rows = np.zeros((0, n))
    sense = np.zeros(n, dtype=np.int32)
    eye = np.eye(n)
    stall, best_err = 0, np.inf
    pos = rot = np.inf
    it = 0
    for it in range(max_iterations + 1):
        pose, jac = model.kinematics(q)
        e = pose_error(pose, target)
        pos, rot = float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:]))
        if pos <= pos_tol and rot <= rot_tol:
            return IKResult(q, True, pos, rot, it)
        err = float(e @ (w * e))
        if err < best_err * (1.0 - 1e-6):
            best_err, stall = err, 0
        else:
            stall += 1
            if stall >= 15:
                break
        if it == max_iterations:
            break
        jw = jac.T * w
        lam = 0.5 * err + 1e-4
        H = jw @ jac + lam * eye
        f = -(jw @ e)
        upper = np.minimum(model.q_max - q, max_step)
        lower = np.maximum(model.q_min - q, -max_step)
        dq, _, status, _ = daqp.solve(H, f, no_rows, upper, lower, sense)
        if status < 1:
            break
        q = np.clip(q + dq, model.q_min, model.q_max)
    return IKResult(q, False, pos, rot, it)
