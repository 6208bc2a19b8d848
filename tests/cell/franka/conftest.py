"""Fixtures of the Franka backend's tests: franky-sim started per module on loopback."""

from __future__ import annotations

import pytest

for _module in ("pylibfranka", "ruckig", "franky_sim", "mujoco"):
    pytest.importorskip(
        _module, reason=f"the franka extra is not installed ({_module}): pip install -e '.[franka]'"
    )

from franky_rig import FrankySim, open_franka_cell  # noqa: E402


@pytest.fixture(scope="module")
def franky_sim():
    with FrankySim() as sim:
        yield sim


@pytest.fixture(scope="module")
def franka_cell(franky_sim):
    cell = open_franka_cell(franky_sim.host)
    try:
        yield cell
    finally:
        cell.close()
