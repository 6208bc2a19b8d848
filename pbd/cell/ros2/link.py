"""The robot link: joint states in, one velocity command out for each, a watchdog.

ros2_control's ``joint_state_broadcaster`` publishes the measured joints at
its rate; the arm's forward velocity controller applies the last
``Float64MultiArray`` it received until the next one. So pbd answers every
joint state with the control law's next command (the control loop is paced
by the robot, as libfranka paces the Franka backend), and when states stop
arriving for ``state_timeout`` it commands zero (the robot holds) and fails
the run: a forward controller would otherwise go on with the last velocity.

Cell time is robot time: the joint states' stamps, from the first one
received (stamps of zero, from drivers that do not stamp, fall back to the
arrival time).
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pbd.cell.errors import CellError
from pbd.ros2.msgs import Float64MultiArray, JointState, seconds
from pbd.ros2.node import Node

HISTORY_S = 5.0
"""Joint states kept to pose camera frames at their stamps, s of robot time."""


class Ros2Fault(CellError):
    """The robot's joint states stopped, or do not name the joints the cell needs."""


@dataclass(frozen=True)
class JointSample:
    """One joint state, in the cell's joint order."""

    stamp: float
    """Cell time, s (robot time since the first state)."""
    q: np.ndarray
    dq: np.ndarray
    fingers_q: np.ndarray
    fingers_dq: np.ndarray
    fingers_effort: np.ndarray


@dataclass(frozen=True)
class Commands:
    """What one control period sends (None: nothing new for that controller)."""

    arm: np.ndarray
    """Arm joint velocities, rad/s, in ``arm_joints`` order."""
    fingers: np.ndarray | None = None
    """Finger joint positions, m."""
    finger_effort: np.ndarray | None = None
    """Finger joints' effort limits (the squeeze), N."""


@dataclass(frozen=True)
class LinkTopics:
    joint_states: str
    arm_commands: str
    gripper_commands: str
    gripper_effort_commands: str
    arm_joints: tuple[str, ...]
    finger_joints: tuple[str, ...]
    state_timeout_s: float
    lockstep: bool = False
    """The robot is a simulator that steps once per command: answer states only while
    the clock waits (:meth:`RobotLink.wait_until`)."""


class RobotLink:
    """Subscribes to the joint states and publishes the commands ``control`` returns."""

    def __init__(
        self, node: Node, topics: LinkTopics, control: Callable[[JointSample], Commands]
    ) -> None:
        self.node = node
        self.topics = topics
        self._control = control
        self._changed = threading.Condition()
        self._history: deque[tuple[float, np.ndarray]] = deque()
        self.latest: JointSample | None = None
        self.fault: str | None = None
        self._origin: float | None = None
        self._names: tuple[str, ...] = ()
        self._index: np.ndarray = np.zeros(0, dtype=int)
        self._silent_since: float | None = None
        """Wall time since which a joint state is owed (None: none is)."""
        self._answered = False
        self._until = 0.0
        """Lockstep: the robot time up to which states are answered."""
        self._closed = False
        n = len(topics.arm_joints)
        self._zero = Float64MultiArray(data=[0.0] * n)
        self._arm = node.publisher(topics.arm_commands, Float64MultiArray)
        self._fingers = node.publisher(topics.gripper_commands, Float64MultiArray)
        self._effort = node.publisher(topics.gripper_effort_commands, Float64MultiArray)
        self._watchdog = threading.Thread(target=self._watch, name="ros2-watchdog", daemon=True)
        node.subscription(topics.joint_states, JointState, self._on_state, latest_only=True)

    # -- state in, command out ------------------------------------------------------
    def _map(self, names: tuple[str, ...]) -> None:
        wanted = self.topics.arm_joints + self.topics.finger_joints
        missing = [j for j in wanted if j not in names]
        if missing:
            raise Ros2Fault(
                f"{self.topics.joint_states} does not name the joints {', '.join(missing)} "
                f"(it names {', '.join(names) or 'none'})"
            )
        self._names = names
        self._index = np.array([names.index(j) for j in wanted], dtype=int)

    def _sample(self, msg: JointState) -> JointSample:
        names = tuple(msg.name)
        if names != self._names:
            self._map(names)
        n, idx = len(self.topics.arm_joints), self._index
        q = np.asarray(msg.position, dtype=float)[idx]
        dq = np.asarray(msg.velocity, dtype=float)[idx] if msg.velocity else np.zeros(len(idx))
        effort = np.asarray(msg.effort, dtype=float)[idx] if msg.effort else np.zeros(len(idx))
        raw = seconds(msg.header.stamp) or time.monotonic()
        if self._origin is None:
            self._origin = raw
        return JointSample(raw - self._origin, q[:n], dq[:n], q[n:], dq[n:], effort[n:])

    def _on_state(self, msg: JointState) -> None:
        if self._closed:
            return
        try:
            sample = self._sample(msg)
        except (Ros2Fault, IndexError) as exc:
            self._fail(str(exc) if isinstance(exc, Ros2Fault) else f"malformed joint state: {exc}")
            return
        with self._changed:
            self._silent_since = None if self.topics.lockstep else time.monotonic()
            self.latest = sample
            self._answered = False
            self._history.append((sample.stamp, sample.q))
            while self._history and self._history[0][0] < sample.stamp - HISTORY_S:
                self._history.popleft()
            if not self.topics.lockstep or sample.stamp < self._until - 1e-9:
                self._answer()
            self._changed.notify_all()

    def _answer(self) -> None:
        """The control law's commands for the latest state (holding the lock)."""
        sample = self.latest
        if sample is None or self._answered or self.fault is not None:
            return
        self._answered = True
        commands = self._control(sample)
        for publisher, values in (
            (self._effort, commands.finger_effort),
            (self._fingers, commands.fingers),
            (self._arm, commands.arm),  # last: a lockstep simulator steps on it
        ):
            if values is not None:
                publisher.publish(Float64MultiArray(data=[float(v) for v in values]))
        if self.topics.lockstep:
            self._silent_since = time.monotonic()  # the next state is owed now

    def _fail(self, reason: str) -> None:
        """Command zero and latch the fault: the run fails, the robot holds."""
        if self._closed:
            return
        if self.fault is None:
            self.fault = reason
        self._arm.publish(self._zero)
        with self._changed:
            self._changed.notify_all()

    def _watch(self) -> None:
        limit = self.topics.state_timeout_s
        while not self._closed:
            time.sleep(limit / 4)
            since = self._silent_since
            silent = 0.0 if since is None else time.monotonic() - since
            if self.fault is None and silent > limit:
                self._fail(
                    f"no joint state on {self.topics.joint_states} for {silent * 1000:.0f} ms "
                    f"(limit {limit * 1000:.0f} ms): commanded zero velocity"
                )

    # -- for the cell ---------------------------------------------------------------
    def connect(self, timeout_s: float) -> JointSample:
        """Wait for the first joint state, then start the watchdog."""
        deadline = time.monotonic() + timeout_s
        with self._changed:
            while self.latest is None and self.fault is None:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise Ros2Fault(
                        f"no joint state on {self.topics.joint_states} within {timeout_s:g} s "
                        f"(ROS_DOMAIN_ID {self.node.domain_id}): is the robot's "
                        "joint_state_broadcaster running?"
                    )
                self._changed.wait(left)
        self.check()
        self._silent_since = time.monotonic()
        self._watchdog.start()
        assert self.latest is not None
        return self.latest

    def check(self) -> None:
        if self.fault is not None:
            raise Ros2Fault(self.fault)

    def recover(self) -> None:
        """Clear a latched fault once joint states arrive again (the watchdog latches
        it anew if they stop); raises Ros2Fault while the robot is still silent."""
        with self._changed:
            since = self._silent_since
            silent = 0.0 if since is None else time.monotonic() - since
            if silent > self.topics.state_timeout_s:
                raise Ros2Fault(
                    f"cannot recover: still no joint state on {self.topics.joint_states}"
                )
            self.fault = None

    def to_cell_time(self, ros_time: float) -> float:
        """Cell time of a ROS stamp (another topic's, on the robot's clock)."""
        return ros_time - (self._origin or 0.0)

    def now(self) -> float:
        latest = self.latest
        return 0.0 if latest is None else latest.stamp

    def wait_until(self, stamp: float) -> None:
        """Block until robot time reaches ``stamp``; raises on a fault.

        In lockstep the robot steps only on commands, so this is where time passes:
        states before ``stamp`` are answered, the one at ``stamp`` waits for the next
        call (as the sim backend's clock runs the control loop only inside ``wait``).
        """
        with self._changed:
            if self.topics.lockstep:
                self._until = max(self._until, stamp)
                if self.now() < stamp - 1e-9:
                    self._answer()
            while self.now() < stamp - 1e-9:
                self.check()
                self._changed.wait(self.topics.state_timeout_s)
        self.check()

    def q_at(self, stamp: float) -> np.ndarray:
        """The joint positions measured closest to ``stamp``."""
        with self._changed:
            history = list(self._history)
        if not history:
            raise Ros2Fault("no joint state received yet")
        stamps = np.array([s for s, _ in history])
        return history[int(np.argmin(np.abs(stamps - stamp)))][1]

    def close(self) -> None:
        """Command zero and stop listening (idempotent)."""
        if self._closed:
            return
        self._arm.publish(self._zero)
        self._closed = True
        if self._watchdog.is_alive():
            self._watchdog.join()
