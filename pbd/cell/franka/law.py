"""The control law of a Franka arm, in a process of its own beside the robot link.

Every robot cycle the link publishes the state and wakes this process (an
eventfd); it turns the goal into the next joint velocity — the shared
:class:`~pbd.cell.arm_control.ArmController` (PID, QP IK, safety filter),
then the jerk-limited filter — and leaves it in the command slot for the
link's next answer. The link never waits for it: a command that is not in
the slot in time is replaced by a braking step within the limits, and the
filter here continues from whatever was sent (the link publishes it). A
slow, stalled or failed law therefore costs the robot no deadline; it only
slows the arm down (see :mod:`pbd.cell.franka.link`).

Messages from the link: ``goal``, ``track`` and ``hold`` (forwarded from the
engine), ``motion`` (a new motion starts at rest: hold, clear a failure).
To the link: ``ready`` with the process id, ``fault`` with a sentence.
"""

from __future__ import annotations

import os
import select
import time
from multiprocessing.connection import Connection

import numpy as np

from pbd.cell.arm_control import ArmController
from pbd.cell.franka.command_filter import JerkLimitedFilter
from pbd.cell.franka.layout import CMD, CMD_ACC, SLOT_SIZE, STATE_SIZE, TIME, Q, joint_velocity
from pbd.cell.franka.limits import CYCLE_S, keep_within
from pbd.cell.franka.link_config import LinkConfig
from pbd.cell.franka.shared import SharedBlock
from pbd.cell.interfaces import JointGoal
from pbd.control.realtime import no_collector_pauses, realtime_priority, single_threaded_blas

JOINT_GAIN = 10.0
"""Largest position gain (1/s) of a joint goal near its target. The shared joint mover
ends a move with a deadbeat ``|e| / dt`` (exact on the sim's ideal integrator); the
jerk-limited filter and the robot's velocity servo add milliseconds of lag, and with it
that gain rings around the target (measured on franky-sim: ±0.05 rad/s, never settled)."""


class Law:
    """The controller and the filter, fed from the state block, answering into the slot."""

    def __init__(self, config: LinkConfig, state_name: str, slot_name: str, wake_fd: int) -> None:
        self.model = config.robot_model()
        limits = config.command_limits()
        keep_within(self.model, limits)
        self.state = SharedBlock(STATE_SIZE, state_name)
        self.slot = SharedBlock(SLOT_SIZE, slot_name)
        self.wake_fd = wake_fd
        self.q = np.zeros(self.model.nq)
        self.dq = np.zeros(self.model.nq)
        world_T_base = np.array(config.world_T_base).reshape(4, 4)
        self.controller = ArmController(
            self.model, world_T_base, config.safety, lambda: (self.q, self.dq)
        )
        self.filter = JerkLimitedFilter(limits)
        self.failed = False

    def run(self, conn: Connection) -> None:
        """Serve messages and wake-ups until the link closes the connection."""
        poller = select.poll()
        poller.register(conn.fileno(), select.POLLIN)
        poller.register(self.wake_fd, select.POLLIN)
        while True:
            ready = {fd for fd, _ in poller.poll()}
            if conn.fileno() in ready and not self._serve(conn):
                return
            if self.wake_fd in ready:
                os.eventfd_read(self.wake_fd)  # every wake-up so far: answer the newest
                if not self.failed:
                    self._answer(conn)

    def _serve(self, conn: Connection) -> bool:
        """Handle the waiting messages; False once the link has gone."""
        while conn.poll():
            try:
                kind, *args = conn.recv()
            except (EOFError, OSError):
                return False
            if kind == "goal":
                self.controller.set_goal(args[0])
            elif kind == "track":
                self.controller.track(args[0], args[1])
            elif kind == "hold":
                self.controller.hold()
            elif kind == "motion":
                self.controller.hold()
                self.failed = False
        return True

    def _answer(self, conn: Connection) -> None:
        started = time.perf_counter()
        s = self.state.read_once()
        if s is None:  # the link is publishing the next state: this answer would be late
            return
        try:
            command, acceleration = self._command(s)
        except Exception as exc:  # reported; the link brakes and faults the motion
            self.failed = True
            conn.send(("fault", f"the control law failed: {type(exc).__name__}: {exc}"))
            return
        self.slot.write([s[TIME], *command, *acceleration, time.perf_counter() - started])

    def _command(self, s: np.ndarray) -> tuple[list[float], list[float]]:
        """The next joint velocity and its acceleration, from one published state."""
        self.q = q = s[Q]
        self.dq = dq = joint_velocity(s)
        sent = s[CMD]
        controller = self.controller
        goal = controller.goal
        # a hold ramps down from the velocity last commanded, not the measured one: a real
        # arm's measurement carries servo ripple, which the ramp would feed back (and so
        # never command rest)
        target = controller.step(q, dq if goal is not None else sent, CYCLE_S).tolist()
        if isinstance(goal, JointGoal):
            target = self._near_goal(goal, q, target)
        self.filter.start_from(sent.tolist(), s[CMD_ACC].tolist())
        return self.filter.step(target), self.filter.acceleration

    def _near_goal(self, goal: JointGoal, q: np.ndarray, target: list[float]) -> list[float]:
        """Each joint at most JOINT_GAIN |q_goal - q| fast, and the TCP no faster than the
        controller asked: clipping joints one by one turns the joint velocity, and with it
        can speed the TCP up (measured: 0.149 m/s from a command of 0.125)."""
        bounds = zip(goal.q.tolist(), q.tolist(), self.filter.dq_max, strict=True)
        capped = []
        for v, (g, x, m) in zip(target, bounds, strict=True):
            b = min(JOINT_GAIN * abs(g - x), m)
            capped.append(-b if v < -b else (b if v > b else v))
        if capped == target:
            return target
        jac = self.model.jacobian(q)
        asked, sent = jac @ np.array(target), jac @ np.array(capped)
        k = min(1.0, _ratio(asked[:3], sent[:3]), _ratio(asked[3:], sent[3:]))
        return [v * k for v in capped]

    def close(self) -> None:
        self.state.close()
        self.slot.close()


def _ratio(asked: np.ndarray, sent: np.ndarray) -> float:
    """How far ``sent`` must shrink to be no longer than ``asked`` (1: it is not longer)."""
    a, b = float(np.linalg.norm(asked)), float(np.linalg.norm(sent))
    return a / b if b > a else 1.0


def main(
    conn: Connection, config: LinkConfig, state_name: str, slot_name: str, wake_fd: int
) -> None:
    """The law process: load the model, report ready, answer until the link goes."""
    try:
        law = Law(config, state_name, slot_name, wake_fd)
    except Exception as exc:
        conn.send(("fault", f"the control law did not start: {type(exc).__name__}: {exc}"))
        return
    try:
        # the law must answer within the cycle: a thread that waits behind ordinary
        # processes, a collector pass or threaded BLAS would make it late. Entered before
        # it reports ready (the first collection alone takes a few hundred ms)
        with single_threaded_blas(), no_collector_pauses(), realtime_priority(below_max=1):
            conn.send(("ready", os.getpid()))
            law.run(conn)
    finally:
        law.close()
