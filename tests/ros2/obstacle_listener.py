"""rclpy reading pbd's obstacle markers (the other end of ``test_obstacles_bridge``).

``python obstacle_listener.py SECONDS``: subscribes to ``/pbd/obstacles``
(visualization_msgs/MarkerArray, latched: it joins after pbd published), prints
``ready``, and once one array arrived (or after SECONDS) one JSON line: the markers
as rclpy decoded them and what the ROS graph shows of the topic's publishers.
"""

from __future__ import annotations

import json
import sys
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from visualization_msgs.msg import MarkerArray

TOPIC = "/pbd/obstacles"


def _marker(m) -> dict:
    p, q, s, c = m.pose.position, m.pose.orientation, m.scale, m.color
    return {
        "frame": m.header.frame_id, "ns": m.ns, "id": m.id, "type": m.type,
        "action": m.action, "position": [p.x, p.y, p.z], "orientation": [q.x, q.y, q.z, q.w],
        "scale": [s.x, s.y, s.z], "color": [c.r, c.g, c.b, c.a], "text": m.text,
        "mesh_resource": m.mesh_resource,
    }  # fmt: skip


def main() -> None:
    seconds = float(sys.argv[1])
    rclpy.init()
    node = rclpy.create_node("pbd_obstacle_listener")
    got: list[list[dict]] = []
    latched = QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
    )
    node.create_subscription(
        MarkerArray, TOPIC, lambda a: got.append([_marker(m) for m in a.markers]), latched
    )
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    print("ready", flush=True)
    end = time.monotonic() + seconds
    while not got and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
    publishers = [
        {"node": i.node_name, "type": i.topic_type, "durability": i.qos_profile.durability.name,
         "reliability": i.qos_profile.reliability.name}
        for i in node.get_publishers_info_by_topic(TOPIC)
    ]  # fmt: skip
    print(json.dumps({"arrays": got, "publishers": publishers}), flush=True)
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
