"""Small symmetric positive-definite solves for compiled kernels (perception's fits, the IK).

Their matrices are 5x5 to 7x7 and SPD; a Cholesky written out here compiles in a
fraction of the time numba needs for its LAPACK-backed ``np.linalg.solve`` (which
dominated the perception kernels' first, uncached compile), and called from a kernel
it costs nothing to reach. Shared by ``pbd.perception`` and ``pbd.control``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def cholesky_lower(a: np.ndarray, low: np.ndarray) -> bool:
    """Write the Cholesky factor of ``a`` (only its lower triangle is read) into the
    lower triangle of ``low``; False where ``a`` is not positive definite."""
    n = a.shape[0]
    for i in range(n):
        for j in range(i + 1):
            s = a[i, j]
            for k in range(j):
                s -= low[i, k] * low[j, k]
            if i == j:
                if s <= 0.0:
                    return False
                low[i, i] = math.sqrt(s)
            else:
                low[i, j] = s / low[j, j]
    return True


@njit(cache=True)
def solve_factored(low: np.ndarray, x: np.ndarray) -> None:
    """Overwrite ``x`` (holding ``b``) with the solution of ``L L^T x = b``."""
    n = x.size
    for i in range(n):  # forward: L z = b
        for k in range(i):
            x[i] -= low[i, k] * x[k]
        x[i] /= low[i, i]
    for i in range(n - 1, -1, -1):  # back: L^T x = z
        for k in range(i + 1, n):
            x[i] -= low[k, i] * x[k]
        x[i] /= low[i, i]


@njit(cache=True)
def solve_spd(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``x`` with ``a x = b`` for a symmetric positive-definite ``a`` (only its lower
    triangle is read); NaNs where ``a`` is not positive definite."""
    n = len(b)
    low = np.zeros((n, n))
    if not cholesky_lower(a, low):
        return np.full(n, np.nan)
    x = b.copy()
    solve_factored(low, x)
    return x
