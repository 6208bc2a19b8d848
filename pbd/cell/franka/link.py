"""The robot link: the 1 kHz loop that drives a Franka arm, in a process of its own.

Every robot cycle (libfranka's ``readOnce`` blocks until the robot's next
state packet, so the robot paces the loop): answer the state at once with
the joint velocity the control law left in the command slot, publish the
state (q, dq, O_T_EE, the external wrench, the command sent) to shared
memory and wake the control law, which computes the next command in a
process of its own (:mod:`pbd.cell.franka.law`) while the robot executes.
The loop itself does what a bare libfranka loop does plus a few copies, so
the law's cost and stalls never reach the robot's deadline: when the slot
holds no answer to the state before, the link sends a braking step of its
own jerk-limited filter from the command last sent (within the limits by
construction) and the law continues from there; a law silent for longer
than LAW_SILENCE_S faults the motion. One libfranka motion spans the session:
it starts at rest, holds with zero velocity between goals, and ends
(``motion_finished``) only once the command is back at zero velocity and
acceleration. The cycle's own bookkeeping works on plain lists of floats
(libfranka's state arrives as lists): on 7-vectors numpy's per-call overhead
costs more than the arithmetic.

The engine's process talks to this one through a pipe (goals in, forwarded to
the law; faults, recordings and recovery results out). A robot error (reflex,
lost connection), a missed deadline or a failed law stops the motion, is
reported once, and waits for ``recover`` (libfranka's automatic error
recovery) or ``close``.
"""

from __future__ import annotations

import math
import os
import pickle
import select
import time
from collections.abc import Sequence
from multiprocessing.connection import Connection
from typing import Any

import numpy as np

from pbd.cell.franka import child
from pbd.cell.franka.command_filter import JerkLimitedFilter
from pbd.cell.franka.cycle_record import CycleRecord
from pbd.cell.franka.layout import DQ_RING, DQ_WINDOW, SLOT_SIZE, STATE_SIZE
from pbd.cell.franka.limits import CYCLE_S
from pbd.cell.franka.link_config import LinkConfig
from pbd.cell.franka.shared import SharedBlock
from pbd.control.realtime import low_cpu_latency, no_collector_pauses

LAW_SILENCE_S = 0.1
"""Longest robot time the link answers with braking steps alone before it faults the
motion (the law has stalled or failed). Not the robot's deadline: a law late for a
few cycles only slows the arm, while the robot gets a command every cycle."""
LAW_START_TIMEOUT_S = 50.0
"""Longest wait for the control-law process to import and load the model (below the
engine's wait for this process, so that the reason it gives is the one reported)."""


FOR_LAW = ("goal", "track", "hold")
"""Messages from the engine that the link forwards to the control law as they came:
still pickled, so the loop never unpickles (nor imports) a goal's types."""


def encode(message: tuple[Any, ...]) -> bytes:
    """A message from the engine's process, marked for the law (``L``) or the link (``K``)."""
    return (b"L" if message[0] in FOR_LAW else b"K") + pickle.dumps(message)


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

        self.pf = pf
        self.config = config
        self.conn = conn
        self.block = SharedBlock(STATE_SIZE, shm_name)
        self.slot = SharedBlock(SLOT_SIZE)
        limits = config.command_limits()
        self.nq = n = len(limits.dq_max)
        self._wake = os.eventfd(0)
        self.law_process, self.law = child.start(
            "pbd.cell.franka.law:main", config, shm_name, self.slot.name, self._wake,
            fds=(self._wake,),
        )  # fmt: skip
        self.brake = JerkLimitedFilter(limits)
        """The link's own filter: braking steps when the law has no command in time."""
        self._ring = 0
        """The row of the state block's joint-velocity ring the next cycle writes."""
        self._at_rest = [0.0] * n
        self._poller = select.poll()  # one registered poll: far cheaper per cycle than
        self._poller.register(conn.fileno(), select.POLLIN)  # Connection.poll's selector
        self._poller.register(self.law.fileno(), select.POLLIN)
        self._deadline_s = config.deadline_s
        self._velocities = pf.JointVelocities
        realtime = pf.RealtimeConfig.kEnforce
        if config.realtime == "ignore":
            realtime = pf.RealtimeConfig.kIgnore
        try:
            self.robot = pf.Robot(config.host, realtime)
            self._configure()
            self.law_pid = self._law_ready()
        except BaseException:
            self._end_law()
            raise
        self.closing = False
        self.faulted = False
        self.stopping = False
        self.recover_requested = False
        self.record: CycleRecord | None = None
        """Per cycle while recording: robot time, the command sent, wall time at
        readOnce's return, robot gap (s), the time to answer (readOnce's return to
        writeOnce's), the whole cycle's work and the law's step for the command sent
        (s; NaN for a braking step) — what benchmarks/franka.py reads."""
        self.time = 0.0
        self._ctrl = None
        self._sent: tuple[Sequence[float], Sequence[float]] = (self._at_rest, self._at_rest)
        """The velocity and acceleration sent in the last cycle (a braking step starts here)."""
        self._answers = math.nan
        """The robot time of the state a command in the slot must answer to be sent."""
        self._law_time = 0.0
        """The robot time of the last state answered with the law's command."""

    def _law_ready(self) -> int:
        """Wait for the control law to report; its process id."""
        if self.law.poll(LAW_START_TIMEOUT_S):
            kind, payload = self.law.recv()
            if kind == "ready":
                return payload
            raise RuntimeError(payload)
        raise RuntimeError(f"the control law did not start within {LAW_START_TIMEOUT_S:.0f} s")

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
        self.time = s.time.to_sec()
        self._publish(s, self._at_rest, self._at_rest, ring=list(s.dq) * DQ_WINDOW)
        return {
            "robot_mode": str(s.robot_mode.name),
            "current_errors": str(s.current_errors),
            "last_motion_errors": str(s.last_motion_errors),
            "has_errors": str(s.current_errors).strip() not in ("", "[]"),
            "q": list(s.q),
            "time": self.time,
            "law_pid": self.law_pid,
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

    def _stop(self, text: str) -> None:
        """Fault and bring the arm to rest within the limits (the robot still runs on the
        last command)."""
        self.stopping = True
        self._fault(text)

    def _motion(self) -> None:
        self.law.send(("motion",))  # before any goal forwarded in this motion
        self._sent = (self._at_rest, self._at_rest)
        self._answers = math.nan  # the first answer is a braking step from rest: rest
        self._ctrl = self.robot.start_joint_velocity_control(self.pf.ControllerMode.JointImpedance)
        self._first = True
        # a collector pass stops the loop for ms
        with no_collector_pauses():
            while self._cycle():
                pass
        self._ctrl = None
        self.stopping = False

    def _next_command(self) -> tuple[Sequence[float], Sequence[float], float]:
        """The law's answer to the state before, if it is in the slot; a braking step
        otherwise. With the law's compute time (NaN for a braking step)."""
        if not (self.stopping or self.closing):
            slot = self.slot.try_read()  # layout: FROM_TIME, VELOCITY, ACCELERATION, LAW_STEP
            if slot is not None and slot[0] == self._answers:
                self._law_time = self.time
                return slot[1:8], slot[8:15], slot[15]
        brake = self.brake
        brake.start_from(*self._sent)
        return brake.step(self._at_rest), brake.acceleration, math.nan

    def _cycle(self) -> bool:
        """One robot cycle; False once the motion has finished (at rest).

        The state is answered at once with the command the law computed from the
        state before (or a braking step); the law then computes the next one from
        this state, in its own process, while the robot executes."""
        robot_state, duration = self._ctrl.readOnce()
        t0 = time.perf_counter()
        velocity, acceleration, law_step = self._next_command()
        out = self._velocities(velocity)
        finished = (self.stopping or self.closing) and self.brake.at_rest()
        if finished:
            out.motion_finished = True
        self._ctrl.writeOnce(out)
        answered = time.perf_counter()
        gap = duration.to_sec()
        self.time = robot_state.time.to_sec()
        self._sent = (velocity, acceleration)
        if finished:
            self._publish(robot_state, velocity, acceleration)
            self._record(velocity, t0, gap, answered, law_step)
            return False
        if self._first:
            self._first, gap, self._law_time = False, CYCLE_S, self.time
        if not self.faulted:
            self._check_deadlines(gap, law=not self.closing)
        self._serve(block=False)
        self._publish(robot_state, velocity, acceleration)
        self._answers = self.time
        if not (self.stopping or self.closing):
            os.eventfd_write(self._wake, 1)
        self._record(velocity, t0, gap, answered, law_step)
        return True

    def _check_deadlines(self, gap: float, law: bool) -> None:
        """Fault (and stop) when the robot went without a command for longer than the
        deadline, or (with ``law``) the control law for longer than LAW_SILENCE_S."""
        if gap > self._deadline_s:
            text = f"{gap * 1000:.0f} ms of robot time passed without a command"
            text = f"{text} {_stopped(self._deadline_s)}"
            self._stop(describe(DeadlineMissed(text), self.config.host))
        elif law and self.time - self._law_time > LAW_SILENCE_S:
            silent = (self.time - self._law_time) * 1000
            self._stop(
                f"the control law sent no command for {silent:.0f} ms {_stopped(LAW_SILENCE_S)}"
            )

    def _record(
        self, velocity: Sequence[float], t0: float, gap: float, answered: float, law_step: float
    ) -> None:
        if self.record is not None:
            end = time.perf_counter()
            self.record.append((self.time, *velocity, t0, gap, answered - t0, end - t0, law_step))

    def _publish(
        self,
        s,
        velocity: Sequence[float],
        acceleration: Sequence[float],
        ring: list[float] | None = None,
    ) -> None:
        """One consistent snapshot of the state block: this cycle's fields, and its measured
        joint velocity into the ring (or the whole ring, ``ring``)."""
        fields = (0, [self.time, *s.q, *s.O_T_EE, *s.O_F_ext_hat_K, *velocity, *acceleration])
        if ring is not None:
            self.block.write_parts(fields, (DQ_RING, ring))
            return
        row = self._ring
        self._ring = (row + 1) % DQ_WINDOW
        self.block.write_parts(fields, (DQ_RING + self.nq * row, s.dq))

    # -- messages from the engine's process and the law ----------------------------
    def _serve(self, block: bool) -> None:
        ready = self._poller.poll(50 if block else 0)
        if not ready:
            return
        fds = {fd for fd, _ in ready}
        if self.law.fileno() in fds:
            self._hear_law()
        if self.conn.fileno() not in fds:
            return
        conn = self.conn
        while conn.poll(0.0):
            raw = conn.recv_bytes()
            if raw[:1] == b"L":
                if not self.faulted:  # a faulted robot takes no goals (nor does the engine)
                    self.law.send_bytes(raw[1:])
                continue
            message = pickle.loads(raw[1:])
            kind = message[0]
            if kind == "record":
                self.record = CycleRecord(self._record_width()) if message[1] else None
            elif kind in ("commands", "timing"):
                rows = self._recorded()
                if kind == "commands":
                    conn.send(("commands", rows[:, 0].copy(), rows[:, 1 : 1 + self.nq]))
                else:
                    conn.send(("timing", rows[:, 1 + self.nq :]))
            elif kind == "recover" and self.faulted:
                self.recover_requested = True  # runs once the motion has come to rest
            elif kind == "recover":
                conn.send(("recovered", None))
            elif kind == "close":
                self.closing = True

    def _hear_law(self) -> None:
        """A failure the law reports, or its end, stops the motion."""
        try:
            _, text = self.law.recv()
        except (EOFError, OSError):
            self._poller.unregister(self.law.fileno())
            text = "the control-law process ended"
        if self.faulted:
            return
        if self._ctrl is not None:
            self._stop(text)
        else:
            self._fault(text)

    def _record_width(self) -> int:
        """Robot time, the command, then wall time, gap, answer, step and the law's step."""
        return 1 + self.nq + 5

    def _recorded(self) -> np.ndarray:
        if self.record is None:
            return np.empty((0, self._record_width()))
        return self.record.rows()

    def _recover(self) -> None:
        self.recover_requested = False
        if not self.faulted:
            self.conn.send(("recovered", None))
            return
        if self.law_process.poll() is not None:
            self.conn.send(("recovered", "the control-law process ended; open the cell again"))
            return
        try:
            self.robot.automatic_error_recovery()
        except Exception as exc:
            self.conn.send(("recovered", describe(exc, self.config.host)))
            return
        self.faulted = False
        self.conn.send(("recovered", None))

    def _end_law(self) -> None:
        self.law.close()  # the law ends at the connection's end
        child.stop(self.law_process, 5.0)
        os.close(self._wake)
        self.slot.close()

    def close(self) -> None:
        self._end_law()
        self.block.close()


def _stopped(allowed_s: float) -> str:
    return f"(allowed {allowed_s * 1000:.0f} ms); the arm was stopped"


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
