"""rclpy's end of the ROS 2 benchmark (run by ``benchmarks/ros2.py``, never alone).

``python ros2_rclpy.py pub N RATE`` publishes N ``sensor_msgs/JointState`` (9 joints,
stamped with the wall clock) at RATE Hz once a subscriber matched;
``python ros2_rclpy.py sub N`` receives until N arrived or 3 s passed without one and
prints one JSON line: count and latencies (receive wall time - stamp), seconds.
Both print ``ready`` first. QoS: reliable, keep last 100, on both ends of every pair.
"""

from __future__ import annotations

import json
import sys
import time
from array import array

import rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState

TOPIC = "/bench/joint_states"
NAMES = [f"joint{i}" for i in range(1, 10)]


def stamp_now(msg: JointState) -> None:
    ns = time.time_ns()
    msg.header.stamp.sec, msg.header.stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000


def publish(node, n: int, rate: float) -> None:
    pub = node.create_publisher(JointState, TOPIC, 100)
    print("ready", flush=True)
    deadline = time.monotonic() + 30.0
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)  # let the match settle on both sides
    msg = JointState()
    msg.name = NAMES
    period = 1.0 / rate
    next_t = time.perf_counter()
    for i in range(n):
        msg.position = array("d", [float(i)] * 9)
        msg.velocity = array("d", [0.0] * 9)
        stamp_now(msg)
        pub.publish(msg)
        next_t += period
        delay = next_t - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
    time.sleep(1.0)


def subscribe(node, n: int) -> None:
    latencies: list[float] = []

    def on_msg(m: JointState) -> None:
        stamp = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
        latencies.append(time.time() - stamp)

    node.create_subscription(JointState, TOPIC, on_msg, 100)
    executor = SingleThreadedExecutor()  # rclpy's default spin cannot keep up at 1 kHz
    executor.add_node(node)
    print("ready", flush=True)
    last, count = time.monotonic(), 0
    limit = time.monotonic() + 120.0
    while len(latencies) < n and time.monotonic() < limit:
        executor.spin_once(timeout_sec=0.05)
        if len(latencies) != count:
            last, count = time.monotonic(), len(latencies)
        elif count and time.monotonic() - last > 3.0:
            break
    print(json.dumps({"received": len(latencies), "latencies": latencies}), flush=True)


def main() -> None:
    mode, n = sys.argv[1], int(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node(f"bench_{mode}")
    if mode == "pub":
        publish(node, n, float(sys.argv[3]))
    else:
        subscribe(node, n)
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
