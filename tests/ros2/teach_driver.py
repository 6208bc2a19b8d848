"""rclpy playing a person with a handheld controller through a whole teach session
(the other end of ``test_teach_ros2``).

``python teach_driver.py SCRIPT.jsonl SECONDS``: plays a teach script (the lines of
``tests/teach/helpers.DemoScript``: ``t``, ``pose``, ``clutch``, ``buttons``) as
``/handheld/pose`` (geometry_msgs/PoseStamped) and ``/handheld/joy`` (sensor_msgs/Joy:
button 0 the clutch, 1-6 keyframe, close, open, perceive, save, register_point, as
docs/ros2.md has them; a keyframe named in the script is the ``keyframe`` button).

It acts as a person watching the robot would, not by the clock: its motions at twice
the script's pace (the waits dropped), and before each press it waits for the arm to
come to rest (``/joint_states`` of ``pbd teach --ros2``); after it, for pbd's answer on
``/pbd/events`` (``refused`` ends the play). Prints ``ready``, then one JSON line: the
events, the presses (with the controller pose at each), what the ROS graph shows
(node names, topic types, the QoS of ``/tf``'s publishers) and ``error`` if any.
"""

from __future__ import annotations

import json
import sys
import threading
import time

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.executors import SingleThreadedExecutor
from ros_graph import graph  # beside this script
from sensor_msgs.msg import JointState, Joy
from std_msgs.msg import String

JOY = ("keyframe", "close", "open", "perceive", "save", "register_point")
KEYFRAMES = ("pre_grasp", "grasp", "post_grasp", "pre_place", "place", "post_place")
ANSWER = {"keyframe": "keyframe", "perceive": "perceive", "close": "pressure",
          "open": "open", "save": "saved"}  # fmt: skip
"""The event that tells a press was done (``close``: the squeeze settled)."""
PERIOD = 0.01
"""Seconds between two samples: the script's 50 Hz lines at twice its pace."""
AT_REST = 1.5e-2
"""rad/s: every joint slower than this in the last :data:`REST_STATES` states."""
REST_STATES = 10


class Played(Exception):
    """The play cannot go on (pbd refused a press, or did not answer)."""


class Driver:
    def __init__(self, node, deadline: float) -> None:
        self.node = node
        self.deadline = deadline
        self.poses = node.create_publisher(PoseStamped, "/handheld/pose", 10)
        self.joys = node.create_publisher(Joy, "/handheld/joy", 50)
        self.lock = threading.Lock()
        self.events: list[dict] = []
        self.speeds: list[float] = []
        node.create_subscription(String, "/pbd/events", self._on_event, 100)
        node.create_subscription(JointState, "/joint_states", self._on_joints, 100)
        self.pose = None
        self.clutch = False
        self.presses: list[dict] = []

    def _on_event(self, msg: String) -> None:
        with self.lock:
            self.events.append(json.loads(msg.data))

    def _on_joints(self, msg: JointState) -> None:
        with self.lock:
            self.speeds = [*self.speeds[-(REST_STATES - 1) :], float(np.max(np.abs(msg.velocity)))]

    # -- what goes out ------------------------------------------------------------------
    def send(self, pressed: str | None = None) -> None:
        now = time.time()
        pose = PoseStamped()
        pose.header.stamp.sec, pose.header.stamp.nanosec = int(now), int(now % 1 * 1e9)
        pose.header.frame_id = "handheld"
        p, q = self.pose["position"], self.pose["orientation"]
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = p["x"], p["y"], p["z"]
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = q["x"], q["y"], q["z"], q["w"]
        joy = Joy()
        joy.header = pose.header
        joy.buttons = [int(self.clutch)] + [int(name == pressed) for name in JOY]
        self.joys.publish(joy)
        self.poses.publish(pose)
        time.sleep(PERIOD)

    def hold_until(self, done, what: str, limit: float = 30.0) -> None:
        """Keep sending the pose (the input timeout would hold the arm) until ``done()``."""
        end = min(time.monotonic() + limit, self.deadline)
        while not done():
            if time.monotonic() > end:
                raise Played(f"gave up waiting for {what}")
            self.send()

    # -- the play -----------------------------------------------------------------------
    def discover(self) -> None:
        """pbd's subscriptions matched, its joint states arriving, and its events too:
        the clutch is engaged (and released, and engaged again) until pbd says so on
        ``/pbd/events`` (an answer published before its writer matched this reader would
        never come). The controller does not move meanwhile: no re-latch offsets it."""
        self.hold_until(
            lambda: (
                self.poses.get_subscription_count() > 0
                and self.joys.get_subscription_count() > 0
                and self.node.count_publishers("/pbd/events") > 0
                and len(self.speeds) >= REST_STATES
            ),
            "pbd teach on ROS 2",
        )

        def engaged() -> bool:
            with self.lock:
                return any(e["kind"] in ("engaged", "relatched") for e in self.events)

        end = min(time.monotonic() + 30.0, self.deadline)
        while not engaged():
            if time.monotonic() > end:
                raise Played("pbd never told the clutch engaged on /pbd/events")
            self.clutch = not self.clutch
            for _ in range(20 if self.clutch else 5):
                self.send()
                if engaged():
                    break
        self.clutch = True

    def at_rest(self) -> bool:
        with self.lock:
            return len(self.speeds) >= REST_STATES and max(self.speeds) < AT_REST

    def press(self, button: str) -> None:
        self.hold_until(self.at_rest, f"the arm to rest before {button}")
        with self.lock:
            seen = len(self.events)
        self.presses.append({"button": button, "pose": self.pose})
        self.send(pressed=button)

        def answered() -> bool:
            with self.lock:
                new = self.events[seen:]
            refused = [e for e in new if e["kind"] == "refused"]
            if refused:
                raise Played(f"pbd refused {button}: {refused[0]['message']}")
            return any(e["kind"] == ANSWER[button] for e in new)

        self.hold_until(answered, f"pbd's answer to {button}")

    def play(self, lines: list[dict]) -> None:
        """Engaged where the script engages first (it starts with the clutch released and
        engages before moving), then the rest of the script."""
        start = next(i for i, line in enumerate(lines) if line["clutch"])
        self.pose, self.clutch = lines[start]["pose"], False
        if any(line["pose"] != self.pose for line in lines[:start]):
            raise Played("the script moves before it engages the clutch")
        self.discover()
        for line in lines[start:]:
            moved = line["pose"] != self.pose or line["clutch"] != self.clutch
            self.pose, self.clutch = line["pose"], line["clutch"]
            for button in line.get("buttons", []):
                self.press("keyframe" if button in KEYFRAMES else button)
            if moved:
                self.send()


def spin(executor: SingleThreadedExecutor, stop: threading.Event) -> None:
    while not stop.is_set():
        executor.spin_once(timeout_sec=0.05)


def main() -> None:
    with open(sys.argv[1], encoding="utf-8") as f:
        lines = [json.loads(line) for line in f]
    deadline = time.monotonic() + float(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node("handheld")
    driver = Driver(node, deadline)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    stop = threading.Event()
    spinner = threading.Thread(target=lambda: spin(executor, stop))
    spinner.start()
    print("ready", flush=True)
    out: dict = {}
    try:
        driver.play(lines)
    except Played as exc:
        out["error"] = str(exc)
    out.update(graph(node))
    with driver.lock:
        out["events"] = list(driver.events)
    out["presses"] = driver.presses
    print(json.dumps(out), flush=True)
    stop.set()
    spinner.join()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
