"""The IK's shortcut, compiled: the undamped least-norm step with a posture term.

Far from singularities and limits (nearly every step of a run) the IK's answer is
``v_p + J^T (J J^T)^-1 (xdot - J v_p)``. Through scipy's BLAS/LAPACK wrappers on a
6x7 Jacobian that cost ~25 µs a step, almost all of it call overhead; written out
as loops and compiled it is ~1 µs. ``make`` compiles the kernels once after
installing (``python -m pbd.control.warmup``); every later process loads them.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pbd.spd import cholesky_lower, solve_factored


@njit(cache=True)
def least_norm_step(jac: np.ndarray, twist: np.ndarray, v_p: np.ndarray, qdot: np.ndarray) -> float:
    """Write ``v_p + J^T (J J^T)^-1 (twist - J v_p)`` into ``qdot``.

    Returns ``1 / trace((J J^T)^-1)``, a guaranteed lower bound of ``sigma_min^2``
    (the caller decides from it whether damping is needed), or 0.0 when ``J J^T``
    is not positive definite (``qdot`` is then left unspecified).
    """
    m, n = jac.shape
    jjt = np.empty((m, m))
    for i in range(m):  # J J^T, lower triangle
        for j in range(i + 1):
            s = 0.0
            for k in range(n):
                s += jac[i, k] * jac[j, k]
            jjt[i, j] = s
    low = np.zeros((m, m))
    if not cholesky_lower(jjt, low):
        return 0.0
    y = np.empty(m)
    for i in range(m):  # the residual twist - J v_p
        s = twist[i]
        for k in range(n):
            s -= jac[i, k] * v_p[k]
        y[i] = s
    solve_factored(low, y)
    trace = 0.0  # trace((L L^T)^-1) = |L^-1|_F^2, column by column of L^-1
    col = np.empty(m)
    for c in range(m):
        for i in range(m):
            s = 1.0 if i == c else 0.0
            for k in range(c, i):
                s -= low[i, k] * col[k]
            col[i] = s / low[i, i] if i >= c else 0.0
            if i >= c:
                trace += col[i] * col[i]
    for k in range(n):
        s = v_p[k]
        for i in range(m):
            s += jac[i, k] * y[i]
        qdot[k] = s
    return 1.0 / trace


@njit(cache=True)
def all_within(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    """Whether ``lo <= x <= hi`` holds element by element (one call, no temporaries)."""
    for i in range(x.size):  # noqa: SIM110 (numba compiles a loop, not a generator)
        if x[i] < lo[i] or x[i] > hi[i]:
            return False
    return True
