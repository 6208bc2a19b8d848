"""rclpy playing a handheld controller (the other end of ``test_teleop``).

``python handheld.py SECONDS``: publishes ``/handheld/pose`` (PoseStamped, a fixed
pose: x 0.1, y 0.2, z 0.3, 90 deg about z) and ``/handheld/joy`` (Joy: the clutch
held, button 5 ("save") pressed once after 1 s) at 50 Hz; prints ``ready`` first.
"""

from __future__ import annotations

import math
import sys
import time

import rclpy
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import Joy


def main() -> None:
    seconds = float(sys.argv[1])
    rclpy.init()
    node = rclpy.create_node("handheld")
    poses = node.create_publisher(PoseStamped, "/handheld/pose", 10)
    joys = node.create_publisher(Joy, "/handheld/joy", 50)
    print("ready", flush=True)
    start = time.monotonic()
    while time.monotonic() - start < seconds:
        t = time.monotonic() - start
        pose = PoseStamped()
        pose.header.stamp.sec, pose.header.stamp.nanosec = 7, 500_000_000
        pose.header.frame_id = "headset"
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = 0.1, 0.2, 0.3
        pose.pose.orientation.z = math.sin(math.pi / 4)
        pose.pose.orientation.w = math.cos(math.pi / 4)
        joy = Joy()
        joy.header = pose.header
        joy.buttons = [1, 0, 0, 0, 0, 1 if 1.0 < t < 1.2 else 0, 0]
        poses.publish(pose)
        joys.publish(joy)
        time.sleep(0.02)
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
