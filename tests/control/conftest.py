"""Shared fixtures of the control tests (models are loaded once per session)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from pbd.control.robot import RobotModel

try:
    from threadpoolctl import threadpool_limits
except ImportError:  # optional: only makes the suite faster on a busy machine
    threadpool_limits = None


@pytest.fixture(scope="session", autouse=True)
def _single_threaded_blas() -> Iterator[None]:
    """Run BLAS single-threaded, as a 1 kHz loop must (see docs/control.md).

    Multi-threaded OpenBLAS on 6x6 problems spins and stalls when the cores
    are shared: the suite takes ~9 s single-threaded and over 2 min without.
    """
    if threadpool_limits is None:
        yield
        return
    with threadpool_limits(limits=1, user_api="blas"):
        yield


@pytest.fixture(scope="session")
def panda() -> RobotModel:
    """The shipped 7-DoF Panda-class arm."""
    return RobotModel.builtin("panda")


@pytest.fixture(scope="session")
def ur5e() -> RobotModel:
    """The shipped 6-DoF UR-class arm."""
    return RobotModel.builtin("ur5e")
