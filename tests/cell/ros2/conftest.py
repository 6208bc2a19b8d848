"""The ros2 backend's tests (an rclpy peer per test, see ``rig``); without the ros2
extras every test here is skipped, saying which package is missing."""

from __future__ import annotations

from pathlib import Path

import pytest

from .rig import MISSING

HERE = Path(__file__).parent


def pytest_collection_modifyitems(config, items):
    if not MISSING:
        return
    skip = pytest.mark.skip(
        reason=f"the ros2 extras are not installed ({', '.join(MISSING)}): "
        "pip install -e '.[ros2,ros2-test]'"
    )
    for item in items:
        if HERE in Path(str(item.fspath)).parents:
            item.add_marker(skip)
