"""The one array layout the control kernels are compiled (and cached) for.

A numba kernel compiles once per argument layout; a Fortran-ordered or float32
argument would compile a new version inside a control step (seconds). Callers pass
their arrays through :func:`c_float64`, which returns them unchanged when they
already are C-ordered float64.
"""

from __future__ import annotations

import numpy as np


def c_float64(values: np.ndarray) -> np.ndarray:
    """``values`` as a C-contiguous float64 array (the same object if it is one)."""
    return np.ascontiguousarray(values, dtype=np.float64)
