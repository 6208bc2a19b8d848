"""franky-sim with objects on its table, and a loopback port that reports MuJoCo's truth.

Run as ``python scene_server.py --hostname H --box NAME X Y Z SX SY SZ YAW ...``:
the FR3 of franky-sim (MuJoCo physics, libfranka's protocol on H:1337/1338)
with free boxes standing on the ground plane (the world's table top, z = 0;
X Y Z is the box's bottom centre). ``H:1400`` answers one line per request:
``poses`` -> a JSON object of body name -> [x, y, z, qw, qx, qy, qz] from
MuJoCo's state (served between physics steps: one physics instant). With
``--camera``, ``H:1401`` serves the hand camera's frames (:class:`Frames`).

``--tag NAME ID SIZE X Y Z`` prints an AprilTag (tag36h11, black square SIZE m)
as a textured quad on the top of box NAME, centred at X Y Z of the box's
bottom-centre frame: perception then reads pixels of a renderer not ours.
"""

from __future__ import annotations

import argparse
import json
import socket
import tempfile
import threading
import xml.etree.ElementTree as ET
from pathlib import Path

import franky_sim
import numpy as np
from franky_sim.mujoco_simulator import MujocoSimulator

TRUTH_PORT = 1400
FRAME_PORT = 1401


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
                reply = self.answer(line.decode().strip())
                conn.sendall(reply if isinstance(reply, bytes) else reply.encode() + b"\n")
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


class Frames(threading.Thread):
    """The hand camera on ``FRAME_PORT``: ``frame`` -> ``H W`` line, then H*W grey bytes;
    ``rgbd`` -> the same, then H*W float32 depths (metres along the optical axis, MuJoCo's
    depth buffer at the same instant; NaN beyond the far plane).

    Rendering (~0.1-0.5 s on a loaded CPU) runs in this thread on its own MjData
    posed from a copy of the physics state, so the physics loop and libfranka's
    1 kHz stream (whose client times out after a second of silence) go on meanwhile.
    """

    def __init__(self, host: str, sim: MujocoSimulator) -> None:
        super().__init__(daemon=True)
        import mujoco

        self.sim = sim
        self.listener = socket.create_server((host, FRAME_PORT))
        self.data = mujoco.MjData(sim.model)

    def run(self) -> None:
        import mujoco

        renderer = mujoco.Renderer(self.sim.model, 480, 640)
        depth_renderer = None  # made at the first rgbd request: most rigs ask for none
        far = self.sim.model.vis.map.zfar * self.sim.model.stat.extent
        while True:
            conn, _ = self.listener.accept()
            with conn, conn.makefile("rb") as lines:
                for line in lines:
                    request = line.strip()
                    if request not in (b"frame", b"rgbd"):
                        break
                    self.data.qpos[:] = self.sim.data.qpos
                    mujoco.mj_forward(self.sim.model, self.data)
                    renderer.update_scene(self.data, camera="hand_camera")
                    rgb = renderer.render()
                    grey = (rgb @ np.array([0.299, 0.587, 0.114])).clip(0, 255).astype(np.uint8)
                    reply = f"{grey.shape[0]} {grey.shape[1]}\n".encode() + grey.tobytes()
                    if request == b"rgbd":
                        if depth_renderer is None:
                            depth_renderer = mujoco.Renderer(self.sim.model, 480, 640)
                            depth_renderer.enable_depth_rendering()
                        depth_renderer.update_scene(self.data, camera="hand_camera")
                        depth = depth_renderer.render().astype(np.float32)
                        depth[depth >= 0.999 * far] = np.nan
                        reply += depth.tobytes()
                    conn.sendall(reply)


def add_tag(
    sim: MujocoSimulator,
    box: str,
    half_z: float,
    tag_id: int,
    size: float,
    at: tuple[float, float, float],
    folder: Path,
) -> None:
    """A tag36h11 quad (with its white ring) on a box, as the sim camera would draw it."""
    import cv2

    from pbd.perception.sim_camera import tag_texture

    tex = tag_texture("tag36h11", tag_id)
    n = tex.shape[0]
    png = folder / f"tag{tag_id}.png"
    cv2.imwrite(str(png), cv2.resize(tex, (n * 20, n * 20), interpolation=cv2.INTER_NEAREST))
    half = size / (n - 2) * n / 2
    x, y, z = at[0], at[1], at[2] - half_z + 2e-4  # body frame: the box's centre
    asset = sim.scene.find("asset")
    ET.SubElement(asset, "texture", name=f"tag{tag_id}", type="2d", file=str(png))
    ET.SubElement(asset, "material", name=f"tag{tag_id}", texture=f"tag{tag_id}")
    corners = [(-half, -half), (half, -half), (half, half), (-half, half)]
    ET.SubElement(
        asset, "mesh", name=f"tag{tag_id}", inertia="shell",
        vertex=" ".join(f"{x + u} {y + v} {z}" for u, v in corners),
        texcoord="0 1 1 1 1 0 0 0", face="0 1 2 0 2 3",
    )  # fmt: skip
    body = next(b for b in sim.worldbody.iter("body") if b.get("name") == box)
    ET.SubElement(
        body, "geom", type="mesh", mesh=f"tag{tag_id}", material=f"tag{tag_id}",
        contype="0", conaffinity="0", mass="0",
    )  # fmt: skip


def add_hand_camera(sim: MujocoSimulator, flange_T_camera: np.ndarray, fy: float, h: int) -> None:
    """A camera on the hand at pbd's mount (flange = panda_link8, optical z forward)."""
    from scipy.spatial.transform import Rotation

    hand = next(b for b in sim.worldbody.iter("body") if b.get("name") == "robot0_hand")
    hand_T_flange = np.eye(4)
    hand_T_flange[:3, :3] = Rotation.from_euler("z", np.pi / 4).as_matrix()
    optical_to_mujoco = np.diag([1.0, -1.0, -1.0, 1.0])  # MuJoCo looks down -z, y up
    pose = hand_T_flange @ flange_T_camera @ optical_to_mujoco
    qx, qy, qz, qw = Rotation.from_matrix(pose[:3, :3]).as_quat()
    fovy = np.degrees(2 * np.arctan(h / 2 / fy))
    ET.SubElement(
        hand, "camera", name="hand_camera", pos=" ".join(map(str, pose[:3, 3])),
        quat=f"{qw} {qx} {qy} {qz}", fovy=str(fovy),
    )  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--hostname", required=True)
    parser.add_argument("--box", nargs=8, action="append", default=[])
    parser.add_argument("--tag", nargs=6, action="append", default=[])
    parser.add_argument("--camera", nargs=5, metavar=("X", "Y", "Z", "FY", "H"))
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="franky-scene-"))
    with MujocoSimulator() as sim:
        sim.add_robot()
        names, half_z = [], {}
        for name, *values in args.box:
            x, y, z, sx, sy, sz, yaw = map(float, values)
            add_box(sim, name, (x, y, z), (sx, sy, sz), yaw)
            names.append(name)
            half_z[name] = sz / 2
        for name, tag_id, size, *at in args.tag:
            add_tag(sim, name, half_z[name], int(tag_id), float(size),
                    tuple(map(float, at)), folder)  # fmt: skip
        if args.camera:
            x, y, z, fy, h = map(float, args.camera)
            add_hand_camera(sim, np.array([[1, 0, 0, x], [0, 1, 0, y], [0, 0, 1, z],
                                           [0, 0, 0, 1.0]]), fy, int(h))  # fmt: skip
        with franky_sim.SimulationServer(sim, hostname_candidates=[args.hostname]) as server:
            truth = Truth(args.hostname, sim, names)
            if args.camera:
                Frames(args.hostname, sim).start()
            while True:
                server.run_once()
                truth.serve()


if __name__ == "__main__":
    main()
