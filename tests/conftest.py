"""Suite-wide set-up: one BLAS thread (the control layer's matrices are tiny; threads
only cost, and the machine running the tests is shared). Set before numpy loads."""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from pathlib import Path

import pytest

MCAP_MAGIC = b"\x89MCAP0\r\n"


@pytest.fixture(autouse=True)
def _recordings_open_in_ros2_tools(request: pytest.FixtureRequest):
    """Every recording a test leaves in its ``tmp_path`` opens in rosbags and the mcap
    package (a file that is not MCAP at all, written to test refusals, is not one)."""
    if "tmp_path" not in request.fixturenames:
        yield
        return
    tmp: Path = request.getfixturevalue("tmp_path")  # before the test: torn down after this
    yield
    for path in sorted(tmp.rglob("*.mcap")):
        with path.open("rb") as f:
            if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
                continue
        from rosbag2_check import check_rosbag2

        check_rosbag2(path)
