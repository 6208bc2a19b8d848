"""The Franka backend's tests (franky-sim rigs in ``franky_rig``, started by each module).

Without the ``franka`` extra every test here is skipped, saying which package is
missing (the modules themselves import without it).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

HERE = Path(__file__).parent
MISSING = [
    m
    for m in ("pylibfranka", "ruckig", "franky_sim", "mujoco")
    if importlib.util.find_spec(m) is None
]


def pytest_collection_modifyitems(config, items):
    if not MISSING:
        return
    skip = pytest.mark.skip(
        reason=f"the franka extra is not installed ({', '.join(MISSING)}): "
        "pip install -e '.[franka]'"
    )
    for item in items:
        if HERE in Path(str(item.fspath)).parents:
            item.add_marker(skip)
