"""Pause, resume and stop through the engine API, ticked step by step.

Pause in the middle of a Move: the arm decelerates within its acceleration
limits and holds (joint speeds reach zero and stay there); resume continues
the same step from where the arm stopped (not from the motion's start), no
finished step is redone, and the task still succeeds.
Stop: status "stopped", the arm at rest, the running step "interrupted".
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from pbd.bt.engine import Engine

from .helpers import PANDA_CELL, PLACEMENT_BAR_M, TENDING, start

PAUSE_TICKS = 850
"""17 simulated seconds at the cell's 50 Hz tick: longer than the Move's 15 s timeout."""


def tick_until(engine: Engine, done, limit: int = 20_000) -> None:
    for _ in range(limit):
        if done():
            return
        engine.tick()
    raise AssertionError("condition not reached")


def running_record(engine: Engine):
    return next((r for r in engine.records() if r.status == "running"), None)


def moving_fast(engine: Engine, pointer: str) -> bool:
    """The step at ``pointer`` is running and the arm is well under way."""
    record = running_record(engine)
    speed = float(np.max(np.abs(engine.cell.arm.qdot)))
    return record is not None and record.pointer == pointer and speed > 0.3


@pytest.fixture(scope="module")
def paused_run(examples: Path) -> dict:
    """Machine tending, paused in the middle of its Move to the survey pose, then resumed."""
    engine, events = start(examples / TENDING, examples / PANDA_CELL)
    with engine:
        return pause_and_resume(engine) | {"engine": engine, "events": events}


def pause_and_resume(engine: Engine) -> dict:
    arm = engine.cell.arm
    qdots: list[np.ndarray] = []
    tick_until(engine, lambda: moving_fast(engine, "/steps/1"))
    before = [(r.pointer, r.status) for r in engine.records()]
    step_at_pause = running_record(engine)
    speed_at_pause = float(np.max(np.abs(arm.qdot)))

    engine.pause()
    assert engine.status == "paused"
    engine.cell.on_step = lambda c: qdots.append(c.arm.qdot.copy())
    q_trace = []
    for _ in range(PAUSE_TICKS):
        assert engine.tick() == "paused"
        q_trace.append(arm.q.copy())
    engine.cell.on_step = None
    records_while_paused = [(r.pointer, r.status) for r in engine.records()]

    calls: list[str] = []
    recover, set_goal = engine.cell.recover, arm.set_goal
    engine.cell.recover = lambda: (calls.append("recover"), recover())[-1]
    arm.set_goal = lambda goal: (calls.append("goal"), set_goal(goal))[-1]
    engine.resume()
    engine.cell.recover, arm.set_goal = recover, set_goal
    end = arm.world_T_base @ arm.model.fk(arm.goal.trajectory.end)
    to_go = []  # the TCP's distance to where the paused motion ends, tick by tick
    for _ in range(50):
        to_go.append(float(np.linalg.norm(arm.tcp_pose()[:3, 3] - end[:3, 3])))
        engine.tick()
    return {
        "resume_calls": calls,
        "to_go_after_resume": np.array(to_go),
        "report": engine.run(),
        "before": before,
        "step_at_pause": step_at_pause,
        "speed_at_pause": speed_at_pause,
        "qdots": np.array(qdots),
        "q_trace": np.array(q_trace),
        "records_while_paused": records_while_paused,
    }


def test_pause_decelerates_within_limits_and_holds(paused_run: dict) -> None:
    engine: Engine = paused_run["engine"]
    model = engine.cell.arm.model
    qdots = paused_run["qdots"]
    dt = engine.cell.clock.period
    assert paused_run["speed_at_pause"] > 0.3  # it really was moving
    # no jerk: every control step changes each joint speed by at most a_max * dt
    steps = np.abs(np.diff(qdots, axis=0))
    assert np.all(steps <= model.a_max * dt + 1e-9)
    # it comes to a standstill within a second and stays there
    second = round(1.0 / dt)
    assert np.all(qdots[second:] == 0.0)
    q_trace = paused_run["q_trace"]
    assert np.all(q_trace[50:] == q_trace[-1])


def test_nothing_advances_while_paused(paused_run: dict) -> None:
    assert paused_run["records_while_paused"] == paused_run["before"]
    kinds = [e.kind for e in paused_run["events"]]
    paused_at = kinds.index("paused")
    assert kinds[paused_at + 1] == "resumed"  # no step event in between


def test_resume_continues_the_same_step(paused_run: dict) -> None:
    report = paused_run["report"]
    assert report.success, report.failure
    for placement in report.placements:
        assert placement["error_m"] <= PLACEMENT_BAR_M
    # the Move paused in the middle was started once and finished once: not redone
    step = paused_run["step_at_pause"]
    executions = [r for r in report.steps if r.pointer == step.pointer]
    assert len(executions) == 1
    assert executions[0] is step
    assert step.status == "success"
    # and so was every other step: each finished step shows once
    counts = Counter(r.pointer for r in report.steps)
    assert set(counts.values()) == {1}
    assert all(r.status == "success" for r in report.steps)
    started = Counter(e.pointer for e in paused_run["events"] if e.kind == "step_started")
    assert started == counts


def test_resume_goes_on_from_where_the_arm_stopped(paused_run: dict) -> None:
    """The rest of the paused motion, timed again from rest: the arm heads on to the
    motion's end, never back to where it began."""
    to_go = paused_run["to_go_after_resume"]
    assert to_go[0] > 0.02  # paused well before the end
    assert np.all(np.diff(to_go) <= 1e-4)
    assert to_go[-1] < 0.5 * to_go[0]


def test_resume_recovers_the_cell_before_it_restores_the_goal(paused_run: dict) -> None:
    # a real arm that faulted while paused takes no goal before its error recovery
    assert paused_run["resume_calls"] == ["recover", "goal"]


def test_paused_time_does_not_count_against_the_step(paused_run: dict) -> None:
    """Paused longer than its timeout, the Move still succeeded: pauses do not count."""
    step = paused_run["step_at_pause"]
    engine: Engine = paused_run["engine"]
    timeout = engine.compiler.primitives[1].step.timeout
    assert PAUSE_TICKS * engine.tick_period > timeout
    assert step.status == "success"
    assert step.duration_s >= PAUSE_TICKS * engine.tick_period


@pytest.fixture(scope="module")
def stopped(examples: Path) -> tuple[Engine, list]:
    """Machine tending, stopped while its first Grasp approaches the tray."""
    engine, events = start(examples / TENDING, examples / PANDA_CELL)
    with engine:
        tick_until(engine, lambda: moving_fast(engine, "/steps/3/alternatives/0"))
        engine.stop()
    return engine, events


def test_stop_interrupts_the_running_step(stopped: tuple[Engine, list]) -> None:
    engine, events = stopped
    assert engine.status == "stopped"
    report = engine.report()
    assert not report.success
    assert report.status == "stopped"
    assert report.failure == "stopped by request"
    last = report.steps[-1]
    assert (last.pointer, last.primitive, last.status) == (
        "/steps/3/alternatives/0",
        "Grasp",
        "interrupted",
    )
    assert [r.status for r in report.steps[:-1]] == ["success"] * 3
    kinds = [e.kind for e in events]
    assert kinds[-3:] == ["step_interrupted", "stopped", "run_finished"]
    assert events[-1].message == "stopped"


def test_stop_leaves_the_arm_at_rest(stopped: tuple[Engine, list]) -> None:
    engine, _ = stopped
    arm = engine.cell.arm
    assert arm.goal is None  # holding, no motion goal
    assert np.all(arm.qdot == 0.0)
    q, t = arm.q.copy(), engine.cell.clock.now()
    for _ in range(10):
        assert engine.tick() == "stopped"  # a stopped run stays stopped
    assert np.all(arm.q == q)
    assert engine.cell.clock.now() == t
    engine.resume()  # resume does not restart a stopped run
    assert engine.status == "stopped"


def test_simulated_time_limit_fails_the_run_and_halts(examples: Path) -> None:
    engine, events = start(examples / TENDING, examples / PANDA_CELL, max_sim_time=1.0)
    with engine:
        report = engine.run()
    assert report.status == "failure"
    assert not report.success
    assert report.failure == "the run exceeded its simulated-time limit of 1 s"
    assert report.steps[-1].status == "interrupted"  # the Move under way when time ran out
    assert np.all(engine.cell.arm.qdot == 0.0)
    assert [e.kind for e in events][-2:] == ["step_interrupted", "run_finished"]
    assert events[-1].message == "failure"
