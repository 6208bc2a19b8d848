"""Operator input through the engine's seam (``pbd.operator``): a Confirm answered yes or
no by an input, its timeout counted in wall time (paused time excluded), nobody to
answer failing at once, and start / pause / resume / stop from an input."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest

from pbd.bt.engine import Engine
from pbd.operator import Command, OperatorRequest, RunState, Unattended

from .helpers import PANDA_CELL, start


class FakeWall:
    """A wall clock the test moves by hand."""

    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


class Desk:
    """An operator input the test speaks through; records what each poll saw."""

    def __init__(self) -> None:
        self.queued: list[OperatorRequest] = []
        self.seen: list[RunState] = []

    def say(self, command: Command) -> None:
        self.queued.append(OperatorRequest(command, "desk"))

    def poll(self, state: RunState) -> list[OperatorRequest]:
        self.seen.append(state)
        queued, self.queued = self.queued, []
        return queued


@pytest.fixture(scope="module")
def ask(examples: Path) -> Path:
    """Confirm (named, 5 s), then a Move home."""
    task = examples / "ask.json"
    steps = [
        {"type": "Confirm", "name": "door check", "message": "Door closed?", "timeout": 5},
        {"type": "Move", "configuration": "home"},
    ]
    task.write_text(json.dumps({"schema_version": 1, "kind": "task", "name": "ask",
                                "steps": steps}))  # fmt: skip
    return task


@pytest.fixture
def engine(ask: Path, examples: Path) -> Iterator[tuple[Engine, Desk, FakeWall, list]]:
    wall, desk = FakeWall(), Desk()
    engine, events = start(ask, examples / PANDA_CELL, operators=[desk], wall_clock=wall)
    with engine:
        yield engine, desk, wall, events


def tick_until_asked(engine: Engine) -> None:
    for _ in range(50):
        engine.tick()
        if engine.question is not None:
            return
    raise AssertionError("the Confirm never asked")


def test_yes_from_an_input_answers_and_the_run_goes_on(engine) -> None:
    engine, desk, _, events = engine
    tick_until_asked(engine)
    assert engine.question.message == "Door closed?" and engine.question.label == "door check"
    assert engine.waiting_for_operator
    desk.say(Command.YES)
    report = engine.run()
    assert report.success, report.failure
    answered = [e for e in events if e.kind == "operator_answered"]
    assert [(e.message, e.data["by"]) for e in answered] == [("yes", "desk")]
    assert engine.question is None


def test_no_fails_the_step_by_name(engine) -> None:
    engine, desk, _, _ = engine
    tick_until_asked(engine)
    desk.say(Command.NO)
    report = engine.run()
    assert report.status == "failure"
    assert report.failure == "step door check (/steps/0): the operator answered no to " \
                             "'Door closed?' (desk)"  # fmt: skip


def test_the_timeout_counts_wall_time_not_simulated_time(engine) -> None:
    engine, _, wall, _ = engine
    tick_until_asked(engine)
    for _ in range(1000):  # 20 s of simulated time, no wall time: still waiting
        engine.tick()
    assert engine.status == "running" and engine.question is not None
    assert engine.cell.clock.now() > 5 * 3
    wall.t += 4.0
    engine.tick()
    assert engine.question is not None
    wall.t += 1.5
    report = engine.run()
    assert report.failure == (
        "step door check (/steps/0): no answer to 'Door closed?' within 5 s (wall time)"
    )


def test_paused_wall_time_does_not_count(engine) -> None:
    engine, desk, wall, events = engine
    tick_until_asked(engine)
    wall.t += 4.0
    desk.say(Command.PAUSE)
    engine.tick()
    assert engine.status == "paused"
    wall.t += 60.0  # a long pause
    desk.say(Command.RESUME)
    engine.tick()
    assert engine.status == "running"
    engine.tick()
    assert engine.question is not None  # 4 s counted of the 5
    assert [e.message for e in events if e.kind in ("paused", "resumed")] == ["desk", "desk"]


def test_an_answer_with_no_question_is_dropped(engine) -> None:
    engine, desk, _, _ = engine
    desk.say(Command.YES)
    engine.tick()  # polled before the Confirm asked
    tick_until_asked(engine)
    for _ in range(10):
        engine.tick()
    assert engine.question is not None  # still asking: the early yes answered nothing


def test_unattended_fails_at_once_with_its_reason(ask: Path, examples: Path) -> None:
    engine, _ = start(ask, examples / PANDA_CELL, operators=[Unattended("nobody is here")])
    with engine:
        report = engine.run()
    assert report.failure == (
        "step door check (/steps/0): no operator can answer 'Door closed?': nobody is here"
    )
    assert report.sim_time_s < 0.2


def test_wait_for_start_then_stop(ask: Path, examples: Path) -> None:
    desk = Desk()
    engine, events = start(ask, examples / PANDA_CELL, operators=[desk], wait_for_start=True)
    with engine:
        before = engine.cell.clock.now()
        for _ in range(20):
            assert engine.tick() == "ready"
        assert engine.cell.clock.now() == before and engine.waiting_for_operator
        desk.say(Command.START)
        assert engine.tick() == "running"
        tick_until_asked(engine)
        desk.say(Command.STOP)
        engine.tick()
        report = engine.report()
    assert report.status == "stopped"
    assert report.failure == "stopped by the operator (desk)"
    assert [s.status for s in report.steps] == ["interrupted"]
    assert [e.kind for e in events if e.kind in ("run_started", "stopped")] == [
        "run_started", "stopped"
    ]  # fmt: skip
