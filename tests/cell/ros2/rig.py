"""The ros2 backend against rclpy: the peer process, the loopback DDS set-up, cell files.

Every test gets a DDS domain of its own (random id) and both ends are confined to
the loopback interface (:func:`pbd.ros2.loopback.loopback_env`): the peer process is
started with that environment, and pbd's side reads it while its node is created
(:func:`environ`), so nothing is set by hand and nothing leaks into other tests.
Without the ``ros2`` and ``ros2-test`` extras the tests skip, saying what is missing.
"""

from __future__ import annotations

import contextlib
import importlib.util
import json
import os
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import pytest

EXAMPLES = Path(__file__).resolve().parents[3] / "examples"
SIM_CELL = EXAMPLES / "cells" / "sim_panda.json"
PEER = Path(__file__).with_name("peer.py")
START_TIMEOUT_S = 60.0
RATE_HZ = 250.0
"""The rig's joint-state rate (robot time): a ros2_control loop of 4 ms."""
STATE_TIMEOUT_MS = 3000.0

MISSING = [
    m
    for m in ("cyclonedds", "rclpy", "std_msgs", "sensor_msgs", "rmw_fastrtps_cpp")
    if importlib.util.find_spec(m) is None
]


def require_ros2() -> None:
    if MISSING:
        pytest.skip(
            f"the ros2 extras are not installed ({', '.join(MISSING)}): "
            "pip install -e '.[ros2,ros2-test]'"
        )


@contextlib.contextmanager
def environ(env: Mapping[str, str]) -> Iterator[None]:
    """``os.environ`` with ``env`` on top, for the duration (pbd's node reads it once)."""
    saved = dict(os.environ)
    os.environ.update(env)
    try:
        yield
    finally:
        os.environ.clear()
        os.environ.update(saved)


def ros2_cell_data(source: Path = SIM_CELL, domain_id: int = 0, **ros2: Any) -> dict:
    """A cell file's JSON on the ros2 backend, its includes made absolute."""
    data = json.loads(source.read_text(encoding="utf-8"))
    data.pop("$schema", None)
    data["backend"] = "ros2"
    data["ros2"] = {
        "domain_id": domain_id,
        "control_rate_hz": RATE_HZ,
        # this machine is shared and not real-time: a loaded core can pause either end
        "state_timeout_ms": STATE_TIMEOUT_MS,
        "lockstep": True,
        **ros2,
    }
    data["objects"] = [
        {"include": str((source.parent / o["include"]).resolve())} if "include" in o else o
        for o in data.get("objects", [])
    ]
    return data


class Ros2Peer:
    """The rclpy robot and camera (``peer.py``) in a child process, on its own domain."""

    def __init__(self, cell: dict, *args: str) -> None:
        from pbd.ros2 import loopback

        require_ros2()
        self.directory = Path(tempfile.mkdtemp(prefix="pbd-ros2-"))
        self.domain_id = int(cell["ros2"]["domain_id"]) or loopback.random_domain_id()
        cell["ros2"]["domain_id"] = self.domain_id
        self.cell_path = self.directory / "cell.json"
        self.cell_path.write_text(json.dumps(cell), encoding="utf-8")
        self.env = loopback.loopback_env(self.directory / "dds", self.domain_id)
        self.args = args
        self.process: subprocess.Popen[bytes] | None = None

    def start(self) -> Ros2Peer:
        log = (self.directory / "peer.log").open("wb")
        self.process = subprocess.Popen(
            [sys.executable, str(PEER), str(self.cell_path), "--rate", str(RATE_HZ), *self.args],
            env={**os.environ, **self.env},
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=log,
            start_new_session=True,
        )
        deadline = time.monotonic() + START_TIMEOUT_S
        out = self.process.stdout
        assert out is not None
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                break
            ready, _, _ = select.select([out], [], [], 0.2)
            if ready and out.readline().strip() == b"ready":
                return self
        err = (self.directory / "peer.log").read_text(errors="replace")[-3000:]
        self.stop()
        raise RuntimeError(f"the rclpy peer did not start: {err}")

    def open_cell(self):
        """The ros2 cell through the backend registry, as ``pbd run`` opens it."""
        from pbd.bt.engine import load_cell
        from pbd.cell.registry import open_cell

        with environ(self.env):
            cell_file, objects, _ = load_cell(self.cell_path)
            return open_cell(cell_file, objects, self.cell_path.parent)

    def stop(self) -> None:
        """Stop the peer by its PID (SIGINT, then SIGKILL) and remove its files."""
        p = self.process
        if p is not None and p.poll() is None:
            os.kill(p.pid, signal.SIGINT)
            try:
                p.wait(5.0)
            except subprocess.TimeoutExpired:
                os.kill(p.pid, signal.SIGKILL)
                p.wait(5.0)
        if p is not None and p.stdout is not None:
            p.stdout.close()
        shutil.rmtree(self.directory, ignore_errors=True)

    def __enter__(self) -> Ros2Peer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
