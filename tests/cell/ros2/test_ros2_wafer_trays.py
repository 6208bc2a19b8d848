"""The paper's wafer-tray stacking task end to end through the ros2 backend.

pbd's side is the engine on the ``ros2`` backend (Cyclone DDS); the other side is an
rclpy node (Fast DDS) playing the ros2_control robot, the gripper's controllers and
the camera driver (``peer.py``). Perception reads the images that came over ROS 2;
the placement error is measured in the peer's world (its ``/sim/truth``), not in
what pbd saw.
"""

from __future__ import annotations

import json
import threading
from pathlib import Path

import numpy as np

from pbd import geometry
from pbd.bt.engine import Engine
from pbd.ros2.msgs import String
from pbd.ros2.node import Node
from pbd.ros2.qos import latched

from .rig import EXAMPLES, Ros2Peer, environ, ros2_cell_data

PLACE_TOLERANCE_M = 0.001


def world_truth(peer: Ros2Peer, timeout_s: float = 10.0) -> dict[str, np.ndarray]:
    """world_T_object of every object in the peer's world (its latched /sim/truth)."""
    got: dict[str, np.ndarray] = {}
    arrived = threading.Event()

    def on_truth(msg: String) -> None:
        got.update({k: np.array(v) for k, v in json.loads(msg.data).items()})
        arrived.set()

    with environ(peer.env), Node("truth_reader") as node:
        node.subscription("/sim/truth", String, on_truth, latched())
        assert arrived.wait(timeout_s), "no /sim/truth from the peer"
    return got


def test_wafer_trays_stacked_over_ros2_within_a_millimetre(tmp_path: Path) -> None:
    with Ros2Peer(ros2_cell_data()) as peer:
        with environ(peer.env):
            engine = Engine.load(
                EXAMPLES / "wafer_tray_stacking.json", peer.cell_path, auto_confirm=True
            )
        with engine:
            assert engine.cell.truth is None  # a real backend: no simulator's knowledge
            report = engine.run()
        truth = world_truth(peer)
    placements = engine.ctx.placements
    assert report.success, report.failure
    assert len(placements) == 3
    for p in placements:
        assert p.error_m <= PLACE_TOLERANCE_M, (p.object, p.error_m)
        target_T_object = geometry.invert(p.world_T_target) @ p.intended
        meant = truth[p.target_instance] @ target_T_object
        error = float(np.linalg.norm(truth[p.object][:3, 3] - meant[:3, 3]))
        assert error <= PLACE_TOLERANCE_M, (p.object, error)
