"""Small symmetric positive-definite solves for the compiled fits (edge refit, fusion).

Their damped normal equations are 5x5 and 6x6 and SPD; a Cholesky written out here
compiles in a fraction of the time numba needs for its LAPACK-backed ``np.linalg.solve``
(which dominated the kernels' first, uncached compile).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def solve_spd(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``x`` with ``a x = b`` for a symmetric positive-definite ``a`` (only its lower
    triangle is read); NaNs where ``a`` is not positive definite."""
    n = len(b)
    low = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1):
            s = a[i, j]
            for k in range(j):
                s -= low[i, k] * low[j, k]
            if i == j:
                if s <= 0.0:
                    return np.full(n, np.nan)
                low[i, i] = math.sqrt(s)
            else:
                low[i, j] = s / low[j, j]
    x = b.copy()
    for i in range(n):  # forward: L z = b
        for k in range(i):
            x[i] -= low[i, k] * x[k]
        x[i] /= low[i, i]
    for i in range(n - 1, -1, -1):  # back: L^T x = z
        for k in range(i + 1, n):
            x[i] -= low[k, i] * x[k]
        x[i] /= low[i, i]
    return x
