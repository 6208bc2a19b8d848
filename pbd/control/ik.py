"""Differential IK: commanded TCP twist -> joint velocities.

:class:`DifferentialIK` replaces the paper's pseudoinverse law (Eq. 2) with a
small QP that keeps its nullspace posture objective and adds joint limits,
bounded behaviour at singularities and a strict task priority.

Formulation (see ``docs/control.md`` for the derivation and measurements).
With the SVD ``J = U S V^T`` split into row-space columns ``V_r`` and
nullspace columns ``V_n``, every joint velocity that realises the twist
direction is

    qdot = s * V_r g + V_n z,        g = S_d^+ U^T xdot,  0 <= s <= 1

where ``S_d^+`` is the selectively damped inverse (damping only on singular
values below ``sigma_threshold``). The primary task is thus a hard constraint
built into the variables (the exact projector), the posture enters only
through the nullspace coordinates ``z``:

    min  w_s (1 - s)^2 + w_p |z - V_n^T k (q_sec - q)|^2
    s.t. lb <= s V_r g + V_n z <= ub      (velocity + braking bounds)

With no bound active the optimum is ``s = 1`` and ``z = V_n^T v_p``, i.e.
exactly ``J^+ xdot + N v_p``: the posture leaks into the task only by
rounding. With bounds active the twist is scaled (direction kept) and the
weight ratio ``w_s / w_p`` = 1e6 makes the scale lexicographically first up
to that ratio, in ONE solve of a 2-variable QP for the 7-DoF arm. The hot
path calls DAQP directly (fastest measured here); any qpsolvers backend
(e.g. ``"osqp"``) solves the identical QP. When the unconstrained optimum
touches no bound it is the QP's solution and the solver is skipped
(``always_solve=True`` disables that shortcut; tests check both agree).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import daqp
import numpy as np
from numpy.typing import NDArray
from scipy.linalg import lapack

from pbd.control.least_norm import all_within, least_norm_step
from pbd.control.robot import RobotModel

Vector = NDArray[np.float64]

log = logging.getLogger(__name__)

_dgesvd = lapack.dgesvd

_INF = 1e30
# Deliberate tolerances: at 1 kHz a joint moves ~1e-3 rad per step, so the
# solver's feasibility tolerance must sit far below that (qpsolvers' OSQP
# default of 1e-5 relative would not).
_OSQP_DEFAULTS: dict[str, Any] = {
    "eps_abs": 1e-9,
    "eps_rel": 1e-9,
    "polishing": True,
    "max_iter": 50000,
    "adaptive_rho_interval": 25,  # deterministic rho updates (default is time-based)
    "raise_error": False,
}


@dataclass(slots=True)
class IKSolution:
    """One IK step: the command and why it is what it is."""

    qdot: Vector
    scale: float
    """Fraction of the commanded twist realised (its direction is kept)."""
    sigma_min: float
    """Smallest singular value of the Jacobian (distance to a singularity).

    When the shortcut skipped the SVD (``solved`` False, not damped) this is a
    guaranteed lower bound, ``sqrt(1 / trace((J J^T)^-1))``, above the damping
    threshold."""
    damped: bool
    """Whether singular-value damping was active."""
    status: int
    """Solver exit flag (1 = optimal for DAQP, 0/1 for qpsolvers backends)."""
    solved: bool
    """Whether the QP solver ran (False: no bound was touched, see ``always_solve``)."""


def _braking_speed(d: Vector, a_dt: Vector, inv_a_dt2: Vector) -> Vector:
    """Largest speed from which braking by ``a dt`` per step stops within ``d`` (exact).

    With ``v = (m + f) a dt`` (integer ``m``, ``0 <= f < 1``) the discrete
    braking sequence ``v, v - a dt, ...`` covers ``a dt^2 ((m+1) f + m(m+1)/2)``;
    inverting that gives the bound. It also implies ``v dt <= d``, and riding
    it decelerates by exactly ``a dt`` per step.
    """
    big_d = d * inv_a_dt2
    m = np.floor(0.5 * (np.sqrt(1.0 + 8.0 * big_d) - 1.0))
    f = np.clip((big_d - 0.5 * m * (m + 1.0)) / (m + 1.0), 0.0, 1.0)
    return (m + f) * a_dt


def braking_bounds(
    q: Vector,
    q_min: Vector,
    q_max: Vector,
    v_max: Vector,
    a_max: Vector,
    dt: float,
) -> tuple[Vector, Vector]:
    """Joint velocity bounds that respect ``v_max`` and stop before the position limits.

    Towards a limit ``d`` away the speed is bounded by the exact
    discrete-time braking speed (see :func:`_braking_speed`, about
    ``sqrt(2 a d)``), so the joint can always stop at ``a_max`` without
    crossing the limit. A joint outside its range may only move back. Zero is
    always inside the bounds, so the QP is always feasible.
    """
    q = np.asarray(q, dtype=float)
    a_dt = a_max * dt
    inv = 1.0 / (a_max * dt * dt)
    hi = np.minimum(_braking_speed(np.maximum(q_max - q, 0.0), a_dt, inv), v_max)
    lo = np.minimum(_braking_speed(np.maximum(q - q_min, 0.0), a_dt, inv), v_max)
    return -lo, hi


class _BoundsBuffer:
    """:func:`braking_bounds` for a fixed arm (upper and lower stacked: one 2n pass).

    Joints farther than ``v_max^2 / 2a + v_max dt`` from a limit are bounded by
    ``v_max`` alone; only when one is closer is the braking speed computed.
    """

    def __init__(self, q_min: Vector, q_max: Vector, v_max: Vector, a_max: Vector) -> None:
        n = q_min.size
        self.n = n
        self._limit = np.r_[q_max, -q_min]
        self._sign = np.r_[np.ones(n), -np.ones(n)]
        self._a = np.r_[a_max, a_max]
        self._v_max = np.r_[v_max, v_max]
        self._d = np.empty(2 * n)
        self._far = np.empty(2 * n, dtype=bool)
        self._dt = -1.0
        self._a_dt = self._a.copy()
        self._inv = self._a.copy()
        self._d_far = self._a.copy()
        self._inner_hi = self._limit[:n].copy()
        self._inner_lo = -self._limit[n:]

    def _set_dt(self, dt: float) -> None:
        self._dt = dt
        n = self.n
        self._a_dt = self._a * dt
        self._inv = 1.0 / (self._a * dt * dt)
        self._d_far = self._v_max**2 / (2.0 * self._a) + 2.0 * self._v_max * dt
        self._inner_hi = self._limit[:n] - self._d_far[:n]
        self._inner_lo = -self._limit[n:] + self._d_far[n:]

    def far(self, q: Vector, dt: float) -> bool:
        """Whether every joint is far enough from its limits for ``+-v_max`` bounds."""
        if dt != self._dt:
            self._set_dt(dt)
        return all_within(q, self._inner_lo, self._inner_hi)

    def compute(self, q: Vector, dt: float, lower: Vector, upper: Vector) -> None:
        """Write the bounds for ``q`` into ``lower`` and ``upper`` (length n)."""
        if dt != self._dt:
            self._set_dt(dt)
        n, d = self.n, self._d
        d[:n] = q
        d[n:] = q
        np.multiply(d, self._sign, out=d)
        np.subtract(self._limit, d, out=d)  # [q_max - q, q - q_min]
        np.greater_equal(d, self._d_far, out=self._far)
        if self._far.all():
            upper[:] = self._v_max[:n]
            np.negative(self._v_max[n:], out=lower)
            return
        np.maximum(d, 0.0, out=d)
        v = np.minimum(_braking_speed(d, self._a_dt, self._inv), self._v_max)
        upper[:] = v[:n]
        np.negative(v[n:], out=lower)


class DifferentialIK:
    """QP differential IK with a strict nullspace posture objective.

    ``posture_gain`` (1/s) turns the posture error into a joint velocity;
    ``sigma_threshold`` is where singular-value damping starts and
    ``max_damping`` its value at an exact singularity (both in the Jacobian's
    mixed m / rad units); ``position_margin`` (rad or m) keeps a sliver away
    from the hard position limits so rounding never crosses them.

    When a bound binds, stage 1 maximises the scale (weights ``scale_weight``
    : ``posture_weight``); with ``second_stage`` a second solve then optimises
    the posture with the scale held at stage 1's (exactly if the twist was
    fully met, within ``priority_tolerance`` otherwise). ``solver`` is
    ``"daqp"`` (called directly, the hot path) or any qpsolvers backend name
    (``"osqp"``, or ``"qpsolvers:daqp"`` for DAQP through qpsolvers);
    ``always_solve`` disables the shortcut that skips the solver when the
    unconstrained optimum touches no bound.
    """

    def __init__(
        self,
        model: RobotModel,
        *,
        posture_gain: float = 1.0,
        sigma_threshold: float = 0.04,
        max_damping: float = 0.04,
        posture_weight: float = 1.0,
        scale_weight: float = 1e6,
        solver: str = "daqp",
        solver_options: Mapping[str, Any] | None = None,
        position_margin: float = 1e-6,
        always_solve: bool = False,
        priority_tolerance: float = 1e-3,
        second_stage: bool = True,
    ) -> None:
        if sigma_threshold <= 0 or max_damping <= 0:
            raise ValueError("sigma_threshold and max_damping must be positive")
        self.model = model
        self.posture_gain = float(posture_gain)
        self.sigma_threshold = float(sigma_threshold)
        self._threshold2 = self.sigma_threshold**2
        self.max_damping = float(max_damping)
        self.solver = solver
        self.always_solve = bool(always_solve)
        n = model.nq
        self._n = n
        self._r = min(6, n)
        self._k = n - self._r
        self._q_min = model.q_min + position_margin
        self._q_max = model.q_max - position_margin
        self._v_max = model.v_max
        self._a_max = model.a_max
        # Reused buffers (the step is allocation-light).
        self._H = np.diag(np.r_[scale_weight, np.full(self._k, posture_weight)])
        self._w_p = float(posture_weight)
        self._w_s = float(scale_weight)
        self.priority_tolerance = float(priority_tolerance)
        self.second_stage = bool(second_stage)
        self._f = np.zeros(1 + self._k)
        self._f[0] = -scale_weight
        self._A = np.zeros((n, 1 + self._k))
        self._row = np.zeros(n)
        self._v_p = np.zeros(n)
        self._neg_v_max = -self._v_max
        self._upper = np.empty(1 + n)
        self._lower = np.empty(1 + n)
        self._upper[0], self._lower[0] = 1.0, 0.0
        self._sense = np.zeros(1 + n, dtype=np.int32)
        self._lo = self._lower[1:]
        self._zp = np.empty(self._k)
        self._bounds = _BoundsBuffer(self._q_min, self._q_max, self._v_max, self._a_max)
        self._hi = self._upper[1:]
        self._daqp_options = {"primal_tol": 1e-10}
        self._qp_options: dict[str, Any] = {}
        self._backend = solver.removeprefix("qpsolvers:")
        if solver == "daqp":
            self._daqp_options.update(solver_options or {})
        else:
            import qpsolvers

            if self._backend not in qpsolvers.available_solvers:
                raise ValueError(
                    f"QP solver {solver!r} not available; have: {qpsolvers.available_solvers}"
                )
            self._qp_options = dict(_OSQP_DEFAULTS) if self._backend == "osqp" else {}
            self._qp_options.update(solver_options or {})

    def bounds(self, q: Vector, dt: float) -> tuple[Vector, Vector]:
        """The joint velocity bounds :meth:`solve` uses at ``q`` (lower, upper)."""
        return braking_bounds(q, self._q_min, self._q_max, self._v_max, self._a_max, dt)

    def solve(
        self,
        q: Vector,
        twist: Vector,
        q_posture: Vector | None,
        dt: float,
        jacobian: NDArray[np.float64] | None = None,
    ) -> IKSolution:
        """Joint velocities realising ``twist`` (base frame, at the TCP) within limits.

        ``q_posture`` is the secondary joint target ``theta_sec`` (None: no
        posture objective). ``jacobian`` may be passed when the caller has
        already computed it for ``q`` (one kinematics pass per step).
        """
        J = self.model.jacobian(q) if jacobian is None else jacobian
        lo, hi = self._lo, self._hi
        bounds = self._bounds
        shortcut = not self.always_solve
        if shortcut and self._r == 6:
            fast = self._unconstrained(q, twist, q_posture, J)
            if fast is not None:
                qdot, sigma_bound = fast
                if bounds.far(q, dt):  # bounds are +-v_max: no need to build them
                    inside = all_within(qdot, self._neg_v_max, self._v_max)
                else:
                    bounds.compute(q, dt, lo, hi)
                    inside = all_within(qdot, lo, hi)
                if inside:
                    return IKSolution(qdot, 1.0, sigma_bound, False, 1, False)
                shortcut = False  # a bound is touched: the QP must decide
        bounds.compute(q, dt, lo, hi)
        u, sig, vt, info = _dgesvd(J)
        if info != 0:
            raise np.linalg.LinAlgError(f"SVD failed (info={info})")
        r, k = self._r, self._k
        sigma_min = float(sig[r - 1])
        damped = sigma_min < self.sigma_threshold
        tw_u = twist @ u if r == 6 else twist @ u[:, :r]
        row = self._row
        zp = self._zp
        if damped:
            # Selective damping: only singular values below the threshold.
            ratio = sig / self.sigma_threshold
            lam2 = np.where(ratio < 1.0, self.max_damping**2 * (1.0 - ratio * ratio), 0.0)
            denom = sig * sig + lam2
            coef = sig / denom * tw_u
            if q_posture is not None:
                # The posture also acts along the damped directions, with weight
                # (1 - sigma/threshold)^2: 1 at the singularity, 0 (with zero slope)
                # at the threshold. The projector stays continuous where the plain
                # nullspace jumps (rank change): no chatter at the singularity.
                h = np.maximum(1.0 - ratio, 0.0)
                coef += h * h * (vt[:r] @ (q_posture - q)) * self.posture_gain
            np.dot(coef, vt[:r], out=row)
        else:
            np.dot(tw_u / sig, vt[:r], out=row)  # s = 1 part of qdot: J^+ xdot
        if k and q_posture is not None:
            np.dot(vt[r:], q_posture - q, out=zp)
            zp *= self.posture_gain
        else:
            zp[:] = 0.0
        if shortcut:
            # The QP's unconstrained optimum (s = 1, z = zp). If no bound is
            # touched it IS the QP's solution, and the solver is not needed.
            qdot = np.dot(zp, vt[r:]) if k else np.zeros(self._n)
            qdot += row
            if not ((qdot > hi).any() or (qdot < lo).any()):
                return IKSolution(qdot, 1.0, sigma_min, damped, 1, False)
        A = self._A
        A[:, 0] = row
        if k:
            A[:, 1:] = vt[r:].T
            np.multiply(zp, -self._w_p, out=self._f[1:])
        # Stage 1: the largest scale the bounds allow (posture nearly ignored).
        x, status = self._stage(self._w_s, 0.0)
        if x is not None and k and self.second_stage:
            # Stage 2: the posture, the scale held at stage 1's. A fully met
            # twist stays fully met; a limited one may give up priority_tolerance
            # so a degenerate optimum cannot throw the nullspace motion between
            # vertices from one step to the next (chatter).
            s1 = float(x[0])
            s_floor = 1.0 if s1 >= 1.0 - 1e-9 else max(s1 - self.priority_tolerance, 0.0)
            w_s2 = self._w_p * max(float(row @ row), 1e-6)
            x2, status2 = self._stage(w_s2, s_floor)
            if x2 is not None:
                x, status = x2, status2
        if x is None:
            # Cannot happen with consistent bounds (zero is feasible); stay safe.
            log.warning("IK QP failed (status %s); commanding zero velocity", status)
            return IKSolution(np.zeros(self._n), 0.0, sigma_min, damped, int(status), True)
        qdot = A @ x
        # Exact feasibility regardless of the solver's tolerance (moves <= tol).
        np.minimum(qdot, hi, out=qdot)
        np.maximum(qdot, lo, out=qdot)
        return IKSolution(qdot, min(float(x[0]), 1.0), sigma_min, damped, int(status), True)

    def _unconstrained(
        self, q: Vector, twist: Vector, q_posture: Vector | None, J: NDArray[np.float64]
    ) -> tuple[Vector, float] | None:
        """The QP's unconstrained optimum without an SVD, if no damping is needed.

        Far from singularities (no damping) the optimum is Eq. 2 exactly,
        ``J^+ xdot + N v_p = v_p + J^T (J J^T)^-1 (xdot - J v_p)``: one 6x6
        Cholesky solve (:func:`least_norm_step`, compiled). ``1 / trace((J J^T)^-1)``
        is a guaranteed lower bound of ``sigma_min^2``; only when it clears the
        damping threshold is the shortcut taken (else None: the SVD path
        decides). Returns the joint velocity and that lower bound of ``sigma_min``.
        """
        v_p = self._v_p
        if self._k and q_posture is not None:
            np.subtract(q_posture, q, out=v_p)
            v_p *= self.posture_gain
        else:
            v_p[:] = 0.0
        qdot = np.empty(self._n)
        lam_low = least_norm_step(J, twist, v_p, qdot)
        if lam_low < self._threshold2:  # also 0.0: J J^T not positive definite
            return None
        return qdot, math.sqrt(lam_low)

    def _stage(self, w_s: float, s_floor: float) -> tuple[Vector | None, int]:
        """Solve the QP with scale weight ``w_s`` and ``s >= s_floor``."""
        self._H[0, 0] = w_s
        self._f[0] = -w_s
        self._lower[0] = s_floor
        if self.solver == "daqp":
            x, _, status, _ = daqp.solve(
                self._H,
                self._f,
                self._A,
                self._upper,
                self._lower,
                self._sense,
                **self._daqp_options,
            )
            return (x if status >= 1 else None), int(status)
        x = self._solve_qpsolvers(w_s, s_floor)
        return x, int(x is not None)

    def _solve_qpsolvers(self, w_s: float, s_floor: float) -> Vector | None:
        """The identical QP through qpsolvers (OSQP & co, not the hot path).

        The scale is substituted ``s = s' / c`` with ``c = sqrt(w_s / w_p)``
        so the Hessian is isotropic: first-order solvers such as OSQP then
        converge to 1e-9 instead of stalling on the 1e6 weight ratio.
        """
        import qpsolvers
        from scipy import sparse

        m = 1 + self._k
        c = float(np.sqrt(w_s / self._w_p))
        P: Any = np.eye(m) * self._w_p
        f = self._f.copy()
        f[0] /= c
        A = self._A.copy()
        A[:, 0] /= c
        lb = np.full(m, -_INF)
        ub = np.full(m, _INF)
        lb[0], ub[0] = s_floor * c, c
        G: Any = np.vstack([A, -A])
        h = np.r_[self._hi, -self._lo]
        if self._backend == "osqp":
            P, G = sparse.csc_matrix(P), sparse.csc_matrix(G)
        x = qpsolvers.solve_qp(P, f, G, h, lb=lb, ub=ub, solver=self._backend, **self._qp_options)
        if x is not None:
            x[0] /= c
        return x


class PseudoinverseIK:
    """The paper's law (Eq. 2), kept as the baseline.

    ``qdot = J^+ xdot + (I - J^+ J) k (theta_sec - theta)``: no limits, no
    damping; it blows up near singularities and ignores joint limits.
    """

    def __init__(self, model: RobotModel, *, posture_gain: float = 1.0) -> None:
        self.model = model
        self.posture_gain = float(posture_gain)
        self._eye = np.eye(model.nq)

    def solve(
        self,
        q: Vector,
        twist: Vector,
        q_posture: Vector | None,
        dt: float,
        jacobian: NDArray[np.float64] | None = None,
    ) -> IKSolution:
        """Joint velocities of Eq. 2 (``dt`` unused; same signature as the QP)."""
        J = self.model.jacobian(q) if jacobian is None else jacobian
        u, sig, vt = np.linalg.svd(J, full_matrices=False)
        j_pinv = (vt.T / sig) @ u.T
        qdot = j_pinv @ twist
        if q_posture is not None:
            qdot += (self._eye - j_pinv @ J) @ (self.posture_gain * (q_posture - q))
        return IKSolution(qdot, 1.0, float(sig[-1]), False, 1, False)
