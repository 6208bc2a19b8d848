"""rclpy listening to a pbd run (the other end of ``test_run_bridge``).

``python listener.py SECONDS``: subscribes to ``/joint_states``, ``/pbd/events``,
``/pbd/tree`` and ``/pbd/objects`` (latched), prints ``ready``, then after SECONDS
(or when stdin closes) one JSON line: what arrived and what the ROS graph shows (node
names, topic types, the QoS of the publishers of ``/tf`` and ``/tf_static``).
"""

from __future__ import annotations

import json
import sys
import threading
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_graph import graph  # beside this script
from sensor_msgs.msg import JointState
from std_msgs.msg import String


def main() -> None:
    seconds = float(sys.argv[1])
    rclpy.init()
    node = rclpy.create_node("pbd_listener")
    got: dict = {"joint_states": [], "events": [], "tree": None, "objects": None}
    latched = QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
    )

    def on_joints(m: JointState) -> None:
        got["joint_states"].append(
            {"stamp": m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, "name": list(m.name),
             "position": list(m.position)}
        )  # fmt: skip

    node.create_subscription(JointState, "/joint_states", on_joints, 100)
    node.create_subscription(String, "/pbd/events", lambda m: got["events"].append(m.data), 100)
    node.create_subscription(
        String, "/pbd/tree", lambda m: got.__setitem__("tree", m.data), latched
    )
    node.create_subscription(
        String, "/pbd/objects", lambda m: got.__setitem__("objects", m.data), latched
    )
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    stop = threading.Event()
    threading.Thread(target=lambda: (sys.stdin.read(), stop.set()), daemon=True).start()
    print("ready", flush=True)
    end = time.monotonic() + seconds
    while time.monotonic() < end and not stop.is_set():
        executor.spin_once(timeout_sec=0.05)
    for _ in range(20):  # what is still in flight
        executor.spin_once(timeout_sec=0.05)

    got.update(graph(node))
    print(json.dumps(got), flush=True)
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
