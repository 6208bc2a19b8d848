"""franky-sim as a test rig: the libfranka-protocol simulator (MuJoCo) on a loopback address.

``FrankySim`` starts the server as a child process bound to a free 127.x.y.z
address (libfranka's ports are fixed, 1337 robot / 1338 Hand, so each server
gets an address of its own), waits for its port and stops it by PID.
``franka_cell_file`` is the cell file of a Franka cell on that address;
``open_franka_cell`` opens it through the backend registry, as ``pbd run`` does.
A conformance suite adds a ``franka`` rig as::

    with FrankySim() as sim:
        cell = open_franka_cell(sim.host)
        try:
            yield cell
        finally:
            cell.close()
"""

from __future__ import annotations

import os
import random
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from pbd.cell.interfaces import Cell
from pbd.cell.registry import open_cell
from pbd.dsl.cell import CellFile

ROBOT_PORT = 1337
START_TIMEOUT_S = 60.0
FRANKY_SIM = Path(sys.executable).with_name("franky-sim")


def _free_loopback_host() -> str:
    """A 127.x.y.z address where nothing listens on libfranka's ports."""
    rng = random.Random()
    for _ in range(100):
        host = f"127.{rng.randint(1, 254)}.{rng.randint(0, 255)}.{rng.randint(1, 254)}"
        try:
            for port in (ROBOT_PORT, ROBOT_PORT + 1):
                with socket.socket() as s:
                    s.bind((host, port))
        except OSError:
            continue
        return host
    raise RuntimeError("no free loopback address for franky-sim")


class FrankySim:
    """One franky-sim server (MuJoCo physics) in a child process."""

    def __init__(self, command: list[str] | None = None, ready_port: int = ROBOT_PORT) -> None:
        self.host = _free_loopback_host()
        self.command = command or [str(FRANKY_SIM), "-s", "mujoco"]
        self.ready_port = ready_port
        self.process: subprocess.Popen[bytes] | None = None

    def start(self) -> FrankySim:
        env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
        self.process = subprocess.Popen(
            [*self.command, "--hostname", self.host],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            env=env,
            start_new_session=True,
        )
        deadline = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                err = self.process.stderr.read().decode(errors="replace")[-2000:]
                raise RuntimeError(f"franky-sim exited with {self.process.returncode}: {err}")
            try:
                socket.create_connection((self.host, self.ready_port), 0.2).close()
                return self
            except OSError:
                time.sleep(0.05)
        self.stop()
        raise RuntimeError(f"franky-sim did not listen on {self.host}:{self.ready_port}")

    def stop(self) -> None:
        """Stop the server by its PID (SIGINT, then SIGKILL)."""
        p = self.process
        if p is None or p.poll() is not None:
            return
        os.kill(p.pid, signal.SIGINT)
        try:
            p.wait(5.0)
        except subprocess.TimeoutExpired:
            os.kill(p.pid, signal.SIGKILL)
            p.wait(5.0)

    def __enter__(self) -> FrankySim:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def franka_cell_file(host: str, **franka: Any) -> CellFile:
    """A Franka cell on ``host`` at franky-sim's defaults (FR3, Hand, no realtime kernel)."""
    return CellFile.model_validate(
        {
            "schema_version": 1,
            "kind": "cell",
            "name": "franky_sim",
            "backend": "franka",
            "franka": {
                "host": host,
                "robot": "fr3",
                "realtime": "ignore",
                # the simulator and this shared machine are not real-time: a loaded
                # core can pause the client for tens of ms of robot time
                "deadline_ms": 1000.0,
                **franka,
            },
            "robot": {"model": "panda"},
            "camera": {
                "mount": {
                    "frame": "tool",
                    "position": {"x": 0.06, "y": 0.0, "z": 0.03},
                    "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
                }
            },
            "gripper": {"max_width": 0.08, "max_speed": 0.05, "max_force": 70.0},
        }
    )


def open_franka_cell(host: str, **franka: Any) -> Cell:
    return open_cell(franka_cell_file(host, **franka), {}, Path.cwd())


SCENE_SERVER = Path(__file__).with_name("scene_server.py")


def body_name(instance_id: str) -> str:
    """The MuJoCo body of a scene instance (``wafer_tray#1`` -> ``wafer_tray_1``)."""
    return instance_id.replace("#", "_")


def scene_command(cell: CellFile, objects: dict[str, Any]) -> list[str]:
    """The scene server's command line for a cell file's scene: its instances as free
    boxes carrying their tags (on their top faces), the camera on the hand."""
    import numpy as np

    args = [sys.executable, str(SCENE_SERVER)]
    for inst in cell.scene.instances:
        otype = objects[inst.type]
        pose = inst.pose.matrix()
        d = otype.dimensions
        yaw = float(np.arctan2(pose[1, 0], pose[0, 0]))
        name = body_name(f"{inst.type}#{inst.tag_id}")
        args += ["--box", name, *map(str, (*pose[:3, 3], d.x, d.y, d.z, yaw))]
        k = otype.instance_tag_ids.index(inst.tag_id)
        for face in otype.tags:
            at = face.pose.matrix()
            if k >= len(face.ids) or not np.allclose(at[:3, :3], np.eye(3)):
                continue  # the scene server prints tags on top faces only
            args += ["--tag", name, str(face.ids[k]), str(face.size), *map(str, at[:3, 3])]
    c = cell.camera
    mount = c.mount.matrix()
    assert np.allclose(mount[:3, :3], np.eye(3)), "the scene server mounts cameras unrotated"
    args += ["--camera", *map(str, mount[:3, 3]), str(c.fy), str(c.height)]
    return args
