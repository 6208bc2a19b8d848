"""The other end of the ros2 backend's tests: rclpy playing a ros2_control robot and a camera.

Run as ``python peer.py CELL.json [--rate HZ] [--camera-hz HZ] [--realtime]`` in the
environment of :func:`pbd.ros2.loopback.loopback_env`. One rclpy node,
``ros2_control_sim``, with what a ros2_control robot and a camera driver offer:

- ``/forward_velocity_controller/commands`` (``std_msgs/Float64MultiArray``): the arm's
  joints integrate each command for one period, within their position limits;
- ``/gripper_controller/commands``: the finger joints (each at width/2) follow the
  commanded positions at the gripper's speed and stop on an object, then squeeze
  with the gripper's force (pbd's simulated gripper and world: the physics);
- ``/joint_states`` (``sensor_msgs/JointState``): arm and finger joints, position,
  velocity, effort, stamped on the robot's clock;
- ``/camera/image_raw`` (mono8) and ``/camera/camera_info``: the world rendered by
  pbd's sim renderer from the hand camera, every ``1/camera-hz`` s of robot time.

By default the simulation runs in lockstep with its controller (as Gazebo or a
hardware-in-the-loop rig can): each arm command advances robot time by one period and
is answered by the next joint state, so a test runs as fast as the round trip. With
``--realtime`` a wall-clock timer steps it at the rate instead, commands or not.

Test hooks: ``/sim/freeze`` (``std_msgs/String``, any text) stops the joint states (the
link to the robot dies) while commands are still received and echoed on
``/sim/commands``; ``/sim/truth`` (``std_msgs/String``, latched) carries the world's
object poses as JSON after every release and on ``/sim/freeze``.
"""

from __future__ import annotations

import argparse
import json
import os
from array import array
from pathlib import Path

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Float64MultiArray, String

from pbd.bt.engine import load_cell
from pbd.cell.cell_file import cell_robot, table_of
from pbd.cell.interfaces import CameraMount, GripperLimits
from pbd.cell.sim.build import sim_object
from pbd.cell.sim.camera import RenderedCamera
from pbd.cell.sim.gripper import SimGripper
from pbd.cell.sim.world import SimWorld
from pbd.perception.camera import CameraModel

START_S = 1000.0
"""Robot time of the first joint state (a robot's clock does not start at zero)."""
KICK_S = 0.2
"""Until the first command, the lockstep sim offers its state this often (wall time):
pbd may not listen yet. Never after: an offer answered twice would step the robot on
a stale command and leave two exchanges in flight."""
FINGERS = ("panda_finger_joint1", "panda_finger_joint2")


class RobotSim:
    def __init__(self, cell_path: Path, rate: float, camera_hz: float, realtime: bool) -> None:
        cell, objects, _ = load_cell(cell_path)
        self.robot = cell_robot(cell, cell_path.parent)
        self.world_T_base = cell.robot.base.matrix()
        self.q = self.robot.home.copy()
        self.dq = np.zeros(self.robot.nq)
        self.dt = 1.0 / rate
        self.t = START_S
        self.world = SimWorld(
            table_of(cell),
            [
                sim_object(f"{i.type}#{i.tag_id}", objects[i.type], i.tag_id, i.pose.matrix())
                for i in cell.scene.instances
            ],
        )
        g, c = cell.gripper, cell.camera
        self.squeeze_n = 0.0
        self.finger_dq = 0.0
        self.gripper = SimGripper(self.world, GripperLimits(g.max_width, g.max_speed, g.max_force))
        self.camera_model = CameraModel(c.width, c.height, c.fx, c.fy, c.cx, c.cy)
        mount = CameraMount(self.robot.flange_frame, c.mount.matrix())
        self.camera = RenderedCamera(
            self.world,
            self.camera_model,
            mount,
            lambda: (
                self.world_T_base
                @ self.robot.frame_pose(self.q, mount.frame)
                @ mount.frame_T_camera
            ),
            lambda: self.t,
            noise_sigma=cell.sim.image_noise,
            seed=cell.sim.seed,
        )
        self.camera_period = 1.0 / camera_hz
        self.next_image = self.t
        self.frozen = False
        self.realtime = realtime
        self.commanded = False
        self.awaiting = False
        """Whether the latest joint state is still unanswered (lockstep: one step each)."""

        self.names = [*self.robot.joint_names, *FINGERS]
        self.node = rclpy.create_node("ros2_control_sim")
        n = self.node
        self.states = n.create_publisher(JointState, "/joint_states", 10)
        self.images = n.create_publisher(Image, "/camera/image_raw", 2)
        self.infos = n.create_publisher(CameraInfo, "/camera/camera_info", 2)
        self.echo = n.create_publisher(Float64MultiArray, "/sim/commands", 100)
        latched = QoSProfile(
            depth=1,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        self.truth = n.create_publisher(String, "/sim/truth", latched)
        n.create_subscription(
            Float64MultiArray, "/forward_velocity_controller/commands", self.on_arm, 10
        )
        n.create_subscription(
            Float64MultiArray, "/gripper_controller/commands", self.on_fingers, 10
        )
        n.create_subscription(
            Float64MultiArray, "/gripper_effort_controller/commands", self.on_effort, 10
        )
        n.create_subscription(String, "/sim/freeze", self.on_freeze, 10)
        n.create_timer(self.dt if realtime else KICK_S, self.on_timer)
        self.publish_truth()

    # -- controllers ------------------------------------------------------------------
    def on_arm(self, msg: Float64MultiArray) -> None:
        self.commanded = True
        if self.frozen:
            self.echo.publish(msg)
            return
        if len(msg.data) != self.robot.nq:
            self.node.get_logger().error(f"command of {len(msg.data)} joints ignored")
            return
        self.dq = np.array(msg.data, dtype=float)
        if not self.realtime and self.awaiting:
            self.awaiting = False
            self.step()

    def on_fingers(self, msg: Float64MultiArray) -> None:
        width = float(sum(msg.data))
        g = self.gripper
        if width < g.width - 1e-9:
            g.grasp(width, g.limits.max_speed, self.squeeze_n)
        else:
            g.move(width, g.limits.max_speed)

    def on_effort(self, msg: Float64MultiArray) -> None:
        self.squeeze_n = float(max(msg.data, default=0.0))  # the next position command uses it

    def on_freeze(self, _msg: String) -> None:
        self.frozen = True
        self.publish_truth()

    def on_timer(self) -> None:
        if self.frozen:
            return
        if self.realtime:
            self.step()
        elif not self.commanded:
            self.publish_state()  # nobody answered yet: offer the state again

    # -- the hardware -----------------------------------------------------------------
    def step(self) -> None:
        q = self.q + self.dq * self.dt
        self.q = np.clip(q, self.robot.q_min, self.robot.q_max)
        self.t += self.dt
        tcp = self.world_T_base @ self.robot.fk(self.q)
        self.world.carry(tcp)
        width = self.gripper.width
        if self.gripper.step(self.dt, tcp) is not None:
            self.publish_truth()
        self.finger_dq = (self.gripper.width - width) / self.dt / 2
        if self.t >= self.next_image - 1e-9:
            self.next_image += self.camera_period
            self.publish_image()
        self.publish_state()

    def stamp(self, header) -> None:
        ns = round(self.t * 1e9)
        header.stamp.sec, header.stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000

    def publish_state(self) -> None:
        g = self.gripper
        msg = JointState()
        self.stamp(msg.header)
        msg.name = self.names
        # array('d'): rclpy checks a list element by element in Python, an array not
        msg.position = array("d", [*self.q, g.width / 2, g.width / 2])
        msg.velocity = array("d", [*self.dq, self.finger_dq, self.finger_dq])
        msg.effort = array("d", [0.0] * self.robot.nq + [g.squeeze_force()] * 2)
        self.awaiting = True
        self.states.publish(msg)

    def publish_image(self) -> None:
        frame = self.camera.capture()
        m = self.camera_model
        img = Image()
        self.stamp(img.header)
        img.header.frame_id = "camera_optical_frame"
        img.height, img.width, img.encoding, img.step = m.height, m.width, "mono8", m.width
        img.data = array("B", frame.image.tobytes())
        info = CameraInfo()
        info.header = img.header
        info.height, info.width = m.height, m.width
        info.distortion_model = "plumb_bob"
        info.k = [m.fx, 0.0, m.cx, 0.0, m.fy, m.cy, 0.0, 0.0, 1.0]
        self.images.publish(img)
        self.infos.publish(info)

    def publish_truth(self) -> None:
        poses = {i: o.pose.tolist() for i, o in self.world.objects.items()}
        self.truth.publish(String(data=json.dumps(poses)))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("cell", type=Path)
    parser.add_argument("--rate", type=float, default=250.0)
    parser.add_argument("--camera-hz", type=float, default=10.0)
    parser.add_argument("--realtime", action="store_true")
    args = parser.parse_args()
    rclpy.init()
    sim = RobotSim(args.cell, args.rate, args.camera_hz, args.realtime)
    executor = SingleThreadedExecutor()  # rclpy's default spin cannot keep up at 1 kHz
    executor.add_node(sim.node)
    print("ready", flush=True)
    parent = os.getppid()
    try:
        while rclpy.ok() and os.getppid() == parent:  # the test that started it is gone: end
            executor.spin_once(timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    finally:
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
