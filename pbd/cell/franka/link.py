"""The robot link: the 1 kHz loop that drives a Franka arm, in a process of its own.

Every robot cycle (libfranka's ``readOnce`` blocks until the robot's next
state packet, so the robot paces the loop): read q, dq, O_T_EE and the
external wrench; the shared control law (:class:`~pbd.cell.arm_control.ArmController`:
PID, QP IK, safety filter) turns the goal into joint velocities; the
jerk-limited filter makes them a signal libfranka accepts; ``writeOnce``
sends it; the state is published to shared memory. One libfranka motion
spans the session: it starts at rest, holds with zero velocity between
goals, and ends (``motion_finished``) only once the filtered command is back
at zero velocity and acceleration. The cycle's own bookkeeping works on
plain lists of floats (libfranka's state arrives as lists): on 7-vectors
numpy's per-call overhead costs more than the arithmetic.

The engine's process talks to this one through a pipe (goals in; faults,
recordings and recovery results out). A robot error (reflex, lost
connection) or a missed deadline stops the motion, is reported once, and
waits for ``recover`` (libfranka's automatic error recovery) or ``close``.
"""

from __future__ import annotations

import select
import time
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from typing import Any

import numpy as np

from pbd.cell.arm_control import ArmController
from pbd.cell.franka.command_filter import JerkLimitedFilter
from pbd.cell.franka.cycle_record import CycleRecord
from pbd.cell.franka.limits import CYCLE_S, LIMITS, JointLimits, keep_within
from pbd.cell.franka.shared import SharedBlock
from pbd.cell.interfaces import JointGoal
from pbd.control.realtime import low_cpu_latency, no_collector_pauses, single_threaded_blas
from pbd.control.safety import SafetyLimits

# -- the shared state block: what the engine's process reads, in the order written -----
TIME, Q, DQ, O_T_EE, WRENCH, CMD = (
    0, slice(1, 8), slice(8, 15), slice(15, 31), slice(31, 37), slice(37, 44),
)  # fmt: skip
STATE_SIZE = 44
DQ_WINDOW = 10
"""Cycles the published joint velocity is averaged over. franky-sim's joint-velocity
servo rings on the light wrist joint (period 2 ms, ±0.08 rad/s at rest, measured);
the mean over 10 ms removes it and lags a real robot's clean signal by 5 ms."""
JOINT_GAIN = 10.0
"""Largest position gain (1/s) of a joint goal near its target. The shared joint mover
ends a move with a deadbeat ``|e| / dt`` (exact on the sim's ideal integrator); the
jerk-limited filter and the robot's velocity servo add milliseconds of lag, and with it
that gain rings around the target (measured on franky-sim: ±0.05 rad/s, never settled)."""


@dataclass(frozen=True)
class LinkConfig:
    """What the link process needs to connect and control (picklable)."""

    host: str
    realtime: str = "enforce"
    robot: str = "fr3"
    """Which published limits apply (:data:`~pbd.cell.franka.limits.LIMITS`)."""
    model: str = "panda"
    tcp_frame: str | None = None
    joints: tuple[str, ...] | None = None
    tool_T_tcp: tuple[float, ...] | None = None
    """The cell's TCP on the tool frame (row-major 4x4), as ``cell_robot`` loads it."""
    model_dir: str = "."
    world_T_base: tuple[float, ...] = tuple(np.eye(4).ravel())
    safety: SafetyLimits = field(default_factory=SafetyLimits)
    margin: tuple[float, float, float] = (0.9, 0.5, 0.5)
    """Fractions of the published velocity, acceleration and jerk the filter uses."""
    deadline_s: float = 0.02
    """Longest robot time between two commands before the link faults (missed deadline)."""
    load_mass: float | None = None
    load_com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    load_inertia: tuple[float, ...] = (0.0,) * 9
    torque_thresholds: tuple[float, ...] | None = None
    force_thresholds: tuple[float, ...] | None = None

    def command_limits(self) -> JointLimits:
        """What the command filter keeps to: the published limits times the margins."""
        return LIMITS[self.robot].scaled(*self.margin)


class DeadlineMissed(RuntimeError):
    """The loop sent no command for longer than the configured deadline."""


def describe(exc: BaseException, host: str) -> str:
    """A robot error as a sentence: what libfranka said, with the reflexes it named."""
    import pylibfranka as pf

    text = str(exc).strip() or type(exc).__name__
    if isinstance(exc, DeadlineMissed):
        return f"missed deadline: {text}"
    if isinstance(exc, pf.NetworkException):
        return f"connection to the Franka at {host} lost: {text}"
    if isinstance(exc, pf.ControlException):
        return f"robot error (reflex) reported by the Franka at {host}: {text}"
    return f"{type(exc).__name__} on the Franka at {host}: {text}"


class Link:
    """The child process's side: connection, control loop, command pipe."""

    def __init__(self, config: LinkConfig, conn: Connection, shm_name: str) -> None:
        import pylibfranka as pf

        from pbd.cell.robots import load_robot

        self.pf = pf
        self.config = config
        self.conn = conn
        self.block = SharedBlock(STATE_SIZE, shm_name)
        self.model = load_robot(
            config.model,
            _path(config.model_dir),
            tcp_frame=config.tcp_frame,
            joints=None if config.joints is None else list(config.joints),
            tool_T_tcp=None if config.tool_T_tcp is None else np.reshape(config.tool_T_tcp, (4, 4)),
        )
        limits = config.command_limits()
        keep_within(self.model, limits)
        world_T_base = np.array(config.world_T_base).reshape(4, 4)
        self.q = np.zeros(self.model.nq)
        self.dq = np.zeros(self.model.nq)
        self._window: list[list[float]] = [[0.0] * self.model.nq] * DQ_WINDOW
        """The last DQ_WINDOW measured joint velocities (slots replaced, never mutated)."""
        self._window_sum = [0.0] * self.model.nq
        self._slot = 0
        self._at_rest = [0.0] * self.model.nq
        self._poller = select.poll()  # one registered poll: far cheaper per cycle than
        self._poller.register(conn.fileno(), select.POLLIN)  # Connection.poll's selector
        self.controller = ArmController(
            self.model, world_T_base, config.safety, lambda: (self.q, self.dq)
        )
        self.filter = JerkLimitedFilter(limits)
        self._deadline_s = config.deadline_s
        self._velocities = pf.JointVelocities
        realtime = pf.RealtimeConfig.kEnforce
        if config.realtime == "ignore":
            realtime = pf.RealtimeConfig.kIgnore
        self.robot = pf.Robot(config.host, realtime)
        self._configure()
        self.closing = False
        self.faulted = False
        self.stopping = False
        self.recover_requested = False
        self.record: CycleRecord | None = None
        """Per cycle while recording: robot time, the command sent, wall time at
        readOnce's return, robot gap (s), the time to answer (readOnce's return to
        writeOnce's) and the whole cycle's work (s) — what benchmarks/franka.py reads."""
        self.time = 0.0
        self._ctrl = None
        self._next: tuple[list[float], Any] = ([], None)
        """The command for the next state, computed in the cycle before (see _cycle)."""

    def _configure(self) -> None:
        c = self.config
        if c.torque_thresholds is not None and c.force_thresholds is not None:
            t, f = list(c.torque_thresholds), list(c.force_thresholds)
            self.robot.set_collision_behavior(t, t, f, f)
        if c.load_mass is not None:
            self.robot.set_load(c.load_mass, list(c.load_com), list(c.load_inertia))

    def info(self) -> dict[str, object]:
        """The robot's state at connection: mode, errors, joints."""
        s = self.robot.read_once()
        dq = list(s.dq)
        self.q, self.dq = np.array(s.q), np.array(dq)
        self._window = [dq] * DQ_WINDOW
        self._window_sum = [v * DQ_WINDOW for v in dq]
        self.time = s.time.to_sec()
        self._publish(s, list(s.q), dq, self._at_rest)
        return {
            "robot_mode": str(s.robot_mode.name),
            "current_errors": str(s.current_errors),
            "last_motion_errors": str(s.last_motion_errors),
            "has_errors": str(s.current_errors).strip() not in ("", "[]"),
            "q": list(s.q),
            "time": self.time,
        }

    # -- the loop ---------------------------------------------------------------
    def run(self) -> None:
        while not self.closing:
            if self.faulted:
                if self.recover_requested:
                    self._recover()
                else:
                    self._serve(block=True)
                continue
            try:
                self._motion()
            except Exception as exc:
                self._ctrl = None  # libfranka cancels the aborted motion
                self._fault(describe(exc, self.config.host))

    def _fault(self, text: str) -> None:
        """Report a fault once; the robot holds until ``recover``."""
        self.faulted = True
        self.conn.send(("fault", text))

    def _motion(self) -> None:
        self.filter.reset()
        self.controller.hold()
        self._next = self._command(self._at_rest, finished=False)
        self._ctrl = self.robot.start_joint_velocity_control(self.pf.ControllerMode.JointImpedance)
        self._first = True
        # threaded BLAS and the garbage collector each stall for ms on shared cores
        with single_threaded_blas(), no_collector_pauses():
            while self._cycle():
                pass
        self._ctrl = None
        self.stopping = False

    def _command(self, velocities: list[float], finished: bool) -> tuple[list[float], Any]:
        """The command as recorded (floats) and as libfranka sends it."""
        out = self._velocities(velocities)
        if finished:
            out.motion_finished = True
        return velocities, out

    def _cycle(self) -> bool:
        """One robot cycle; False once the motion has finished (at rest).

        The state is answered at once with the command computed in the previous
        cycle; the control law then computes the next one from this state while the
        robot executes. The robot's deadline covers only the answer (as short as a
        loop with no computation at all); the control law gets the rest of the cycle
        and acts one cycle (1 ms) later than it would inline."""
        robot_state, duration = self._ctrl.readOnce()
        t0 = time.perf_counter()
        command, out = self._next
        self._ctrl.writeOnce(out)
        answered = time.perf_counter()
        gap = duration.to_sec()
        self.time = robot_state.time.to_sec()
        if out.motion_finished:
            self._publish(robot_state, robot_state.q, self._averaged(robot_state.dq), command)
            if self.record is not None:
                self.record.append(self.time, command, t0, gap, answered - t0, answered - t0)
            return False
        if self._first:
            self._first, gap = False, CYCLE_S
        if gap > self._deadline_s and not self.faulted:
            # the robot still runs on the last command: stop it within the limits first
            self.stopping = True
            self._fault(describe(DeadlineMissed(
                f"{gap * 1000:.0f} ms of robot time passed without a command "
                f"(allowed {self.config.deadline_s * 1000:.0f} ms); the arm was stopped"
            ), self.config.host))  # fmt: skip
        self._serve(block=False)
        q = robot_state.q
        dq = self._averaged(robot_state.dq)
        self.q = q_now = np.array(q)
        self.dq = dq_now = np.array(dq)
        stopping = self.closing or self.stopping
        controller = self.controller
        goal = controller.goal
        if stopping:
            target = self._at_rest
        else:
            # a hold ramps down from the velocity last commanded, not the measured one: a
            # real arm's measurement carries servo ripple, which the ramp would feed back
            # (and so never command rest)
            dq_from = dq_now if goal is not None else np.array(self.filter.velocity)
            target = controller.step(q_now, dq_from, CYCLE_S).tolist()
        if isinstance(goal, JointGoal):
            target = self._near_goal(goal, q_now, target)
        following = self.filter.step(target)
        self._next = self._command(following, stopping and self.filter.at_rest())
        self._publish(robot_state, q, dq, command)
        if self.record is not None:
            self.record.append(self.time, command, t0, gap, answered - t0, time.perf_counter() - t0)
        return True

    def _averaged(self, dq_raw: list[float]) -> list[float]:
        """The measured joint velocity averaged over the last DQ_WINDOW cycles."""
        slot = self._slot
        old, self._window[slot] = self._window[slot], dq_raw
        self._slot = (slot + 1) % DQ_WINDOW
        total = self._window_sum
        for i, (new, before) in enumerate(zip(dq_raw, old, strict=True)):
            total[i] += new - before
        return [v / DQ_WINDOW for v in total]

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

    def _publish(self, s, q: list[float], dq: list[float], command: list[float]) -> None:
        """One consistent snapshot of the state block (the layout of TIME ... CMD)."""
        self.block.write([self.time, *q, *dq, *s.O_T_EE, *s.O_F_ext_hat_K, *command])

    # -- commands from the engine's process ---------------------------------------
    def _serve(self, block: bool) -> None:
        conn = self.conn
        if not block and not self._poller.poll(0):
            return
        while conn.poll(0.05 if block else 0.0):
            message = conn.recv()
            kind = message[0]
            if kind in ("goal", "track", "hold") and self.faulted:
                pass  # a faulted robot takes no goals (the engine's side refuses them too)
            elif kind == "goal":
                self.controller.set_goal(message[1])
            elif kind == "track":
                self.controller.track(message[1], message[2])
            elif kind == "hold":
                self.controller.hold()
            elif kind == "record":
                self.record = CycleRecord(self._record_width()) if message[1] else None
            elif kind in ("commands", "timing"):
                rows = self._recorded()
                if kind == "commands":
                    conn.send(("commands", rows[:, 0].copy(), rows[:, 1 : 1 + self.model.nq]))
                else:
                    conn.send(("timing", rows[:, 1 + self.model.nq :]))
            elif kind == "recover" and self.faulted:
                self.recover_requested = True  # runs once the motion has come to rest
            elif kind == "recover":
                conn.send(("recovered", None))
            elif kind == "close":
                self.closing = True
            block = False

    def _record_width(self) -> int:
        """Robot time, the command, then wall time, gap, answer and step."""
        return 1 + self.model.nq + 4

    def _recorded(self) -> np.ndarray:
        if self.record is None:
            return np.empty((0, self._record_width()))
        return self.record.rows()

    def _recover(self) -> None:
        self.recover_requested = False
        if not self.faulted:
            self.conn.send(("recovered", None))
            return
        try:
            self.robot.automatic_error_recovery()
        except Exception as exc:
            self.conn.send(("recovered", describe(exc, self.config.host)))
            return
        self.faulted = False
        self.conn.send(("recovered", None))

    def close(self) -> None:
        self.block.close()


def _ratio(asked: np.ndarray, sent: np.ndarray) -> float:
    """How far ``sent`` must shrink to be no longer than ``asked`` (1: it is not longer)."""
    a, b = float(np.linalg.norm(asked)), float(np.linalg.norm(sent))
    return a / b if b > a else 1.0


def _path(text: str):
    from pathlib import Path

    return Path(text)


def main(conn: Connection, config: LinkConfig, shm_name: str) -> None:
    """The link process: connect, report, run until closed.

    While it lives it holds a CPU latency request (:func:`low_cpu_latency`): the loop
    sleeps in ``readOnce`` every cycle and must not wake on a CPU in deep idle."""
    with low_cpu_latency() as low_latency:
        try:
            link = Link(config, conn, shm_name)
            info = link.info() | {"low_cpu_latency": low_latency}
        except Exception as exc:
            conn.send(("fault", f"cannot connect to the Franka at {config.host}: {exc}"))
            return
        conn.send(("ready", info))
        try:
            link.run()
        finally:
            link.close()
            conn.send(("closed", None))
