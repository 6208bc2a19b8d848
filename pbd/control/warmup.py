"""Compile the control kernels before the first control step needs them.

The IK's shortcut, the safety filter and the PID's arithmetic are numba kernels
cached beside their modules: the first use after installing compiles them (a few
seconds), every later process loads them (tens of ms).
``make`` runs ``python -m pbd.control.warmup`` once after installing, the commands call
:func:`warm_up` before they start, and every arm controller calls it when it is built
(in the Franka link's process too, before its 1 kHz loop: a first cycle that loaded
the kernels took over 100 ms and faulted as a missed deadline), so no control step
stalls on loading or compiling them.
"""

from __future__ import annotations

import time

import numpy as np

from pbd.control.least_norm import all_within, least_norm_step
from pbd.control.pid import TaskSpacePID
from pbd.control.safety import SafetyFilter, SafetyLimits


def warm_up() -> float:
    """Run the kernels once with the types a control step gives them (Pinocchio's
    Jacobian is Fortran-ordered, a caller's may be C-ordered); returns the seconds it
    took."""
    start = time.perf_counter()
    jac = np.hstack([np.eye(6), np.zeros((6, 1))])
    qdot = np.empty(7)
    for layout in (np.asfortranarray(jac), np.ascontiguousarray(jac)):
        least_norm_step(layout, np.ones(6), np.zeros(7), qdot)
    all_within(qdot, np.full(7, -2.0), np.full(7, 2.0))
    SafetyFilter(SafetyLimits())(np.ones(6), np.zeros(3), 0.001)
    TaskSpacePID().update(np.eye(4), np.eye(4), 0.001)  # pose error, log map, twist
    return time.perf_counter() - start


if __name__ == "__main__":
    print(f"control kernels ready ({warm_up():.1f} s)")
