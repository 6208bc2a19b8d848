"""franky-sim with objects on its table, and a loopback port that reports MuJoCo's truth.

Run as ``python scene_server.py --hostname H --box NAME X Y Z SX SY SZ YAW ...``:
the FR3 of franky-sim (MuJoCo physics, libfranka's protocol on H:1337/1338)
with free boxes standing on the ground plane (the world's table top, z = 0;
X Y Z is the box's bottom centre). ``H:1400`` answers one line per request:
``poses`` -> a JSON object of body name -> [x, y, z, qw, qx, qy, qz] from
MuJoCo's state. The physics loop and the requests share one thread, so a
reply is one consistent physics instant.
"""

from __future__ import annotations

import argparse
import json
import socket
import xml.etree.ElementTree as ET

import franky_sim
from franky_sim.mujoco_simulator import MujocoSimulator

TRUTH_PORT = 1400


def add_box(sim: MujocoSimulator, name: str, pos, size, yaw: float) -> None:
    x, y, z = pos
    sx, sy, sz = size
    import math

    body = ET.SubElement(
        sim.worldbody,
        "body",
        name=name,
        pos=f"{x} {y} {z + sz / 2}",
        quat=f"{math.cos(yaw / 2)} 0 0 {math.sin(yaw / 2)}",
    )
    ET.SubElement(body, "freejoint", name=f"{name}_joint")
    ET.SubElement(
        body, "geom", type="box", size=f"{sx / 2} {sy / 2} {sz / 2}", mass="0.15",
        friction="1.5 0.02 0.001", condim="4", rgba="0.8 0.8 0.75 1",
    )  # fmt: skip


class Truth:
    """Non-blocking line requests on a TCP port, served between physics steps."""

    def __init__(self, host: str, sim: MujocoSimulator, names: list[str]) -> None:
        self.sim, self.names = sim, names
        self.listener = socket.create_server((host, TRUTH_PORT))
        self.listener.setblocking(False)
        self.clients: list[tuple[socket.socket, bytearray]] = []

    def serve(self) -> None:
        try:
            conn, _ = self.listener.accept()
            conn.setblocking(False)
            self.clients.append((conn, bytearray()))
        except BlockingIOError:
            pass
        for conn, buf in list(self.clients):
            try:
                data = conn.recv(4096)
            except BlockingIOError:
                continue
            except OSError:
                data = b""
            if not data:
                conn.close()
                self.clients.remove((conn, buf))
                continue
            buf += data
            while b"\n" in buf:
                line, _, rest = bytes(buf).partition(b"\n")
                buf[:] = rest
                conn.setblocking(True)
                conn.sendall(self.answer(line.decode().strip()).encode() + b"\n")
                conn.setblocking(False)

    def answer(self, request: str) -> str:
        if request != "poses":
            return json.dumps({"error": f"unknown request {request!r}"})
        import mujoco

        model, data = self.sim.model, self.sim.data
        out = {}
        for name in self.names:
            bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
            out[name] = [*map(float, data.xpos[bid]), *map(float, data.xquat[bid])]
        return json.dumps(out)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--hostname", required=True)
    parser.add_argument("--box", nargs=8, action="append", default=[])
    args = parser.parse_args()
    with MujocoSimulator() as sim:
        sim.add_robot()
        names = []
        for name, *values in args.box:
            x, y, z, sx, sy, sz, yaw = map(float, values)
            add_box(sim, name, (x, y, z), (sx, sy, sz), yaw)
            names.append(name)
        with franky_sim.SimulationServer(sim, hostname_candidates=[args.hostname]) as server:
            truth = Truth(args.hostname, sim, names)
            while True:
                server.run_once()
                truth.serve()


if __name__ == "__main__":
    main()
