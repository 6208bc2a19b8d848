"""rclpy reading pbd's depth points (the other end of ``test_points_bridge``).

``python points_listener.py SECONDS``: subscribes to ``/pbd/camera/points``
(sensor_msgs/PointCloud2), prints ``ready``, and once one cloud arrived (or after
SECONDS) one JSON line: the cloud as rclpy decoded it (fields, frame, the points).
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import PointCloud2

TOPIC = "/pbd/camera/points"


def _cloud(m: PointCloud2) -> dict:
    points = np.frombuffer(bytes(m.data), "<f4").reshape(-1, m.point_step // 4)
    return {
        "frame": m.header.frame_id, "width": m.width, "height": m.height,
        "fields": [[f.name, f.offset, f.datatype, f.count] for f in m.fields],
        "point_step": m.point_step, "points": points.tolist(),
    }  # fmt: skip


def main() -> None:
    seconds = float(sys.argv[1])
    rclpy.init()
    node = rclpy.create_node("pbd_points_listener")
    got: list[dict] = []
    node.create_subscription(PointCloud2, TOPIC, lambda m: got.append(_cloud(m)), 10)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    print("ready", flush=True)
    end = time.monotonic() + seconds
    while not got and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
    print(json.dumps({"clouds": got[:1]}), flush=True)
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
