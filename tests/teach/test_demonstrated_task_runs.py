"""A demonstration given as people give it — no survey, a look pressed while carrying —
still becomes a task that runs on the sim cell: what the session saw on its own looks is
looked for first, and a look pressed where only the held part is in view is no step."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from pbd.cli import app
from pbd.teach.demo import DemoAction
from pbd.teach.dry_run import dry_run
from pbd.teach.session import TeachSession
from pbd.teach.sources import ScriptSource
from pbd.teach.task_builder import demonstrated_task, write_task

from .helpers import TAUGHT_GRASP, TAUGHT_PLACE, copy_examples, pick_place_demo, sim_cell

runner = CliRunner()


@pytest.fixture(scope="module")
def demonstrated(tmp_path_factory):
    """The tray onto the plate, no survey, a perceive pressed beside the plate mid-carry."""
    tmp = tmp_path_factory.mktemp("teach_no_survey")
    examples = copy_examples(tmp)
    library = examples / "objects" / "trays.json"
    cell, objects = sim_cell(examples)
    try:
        script = pick_place_demo(
            cell, "wafer_tray#1", "stack_plate#20", TAUGHT_GRASP, TAUGHT_PLACE,
            survey=False, look_while_carrying=True,
        )  # fmt: skip
        source = ScriptSource(script.lines, cell.clock.now)
        session = TeachSession(cell, objects, source, library=library)
        session.run_until(lambda: source.finished, script.t + 1.0)
    finally:
        cell.close()
    return examples, library, session


def test_what_the_task_needs_is_looked_for_first_and_a_blind_look_is_no_step(demonstrated):
    examples, library, session = demonstrated
    assert not [a for a in session.actions if a.kind == "perceive"]
    blind = [e for e in session.events if e.kind == "perceive"]
    assert blind and "nothing in view but the held wafer_tray#1" in blind[0].message
    assert "refused" not in {e.kind for e in session.events}
    task = demonstrated_task("demo", session.actions, library, examples / "t.json",
                             session.sightings)  # fmt: skip
    steps = task.document["steps"]
    assert [s["type"] for s in steps] == ["Move", "Perceive", "Move", "Perceive", "Grasp",
                                          "Place"]  # fmt: skip
    assert steps[1]["objects"] == ["wafer_tray#1"] and steps[3]["objects"] == ["stack_plate#20"]
    assert steps[5] == {"type": "Place", "object": "wafer_tray#1", "on": "stack_plate#20"}
    assert len(task.added) == 2


def test_the_written_task_runs_to_success_on_the_sim_cell(demonstrated):
    examples, library, session = demonstrated
    path = examples / "no_survey.json"
    write_task(path, "no_survey", session.actions, library, session.sightings)
    outcome = dry_run(path, examples / "cells" / "sim_panda.json")
    assert outcome.success, outcome.message
    assert "ran to the end" in outcome.message


def test_without_the_first_looks_the_same_task_fails_where_the_demonstration_did(demonstrated):
    """What the issue saw: the grasp of a tray no step perceived fails."""
    examples, library, session = demonstrated
    path = examples / "bare.json"
    write_task(path, "bare", session.actions, library, session.sightings)
    doc = json.loads(path.read_text())
    doc["steps"] = doc["steps"][4:]  # drop the added first looks
    path.write_text(json.dumps(doc))
    outcome = dry_run(path, examples / "cells" / "sim_panda.json")
    assert not outcome.success and "wafer_tray#1" in outcome.message


def test_an_instance_never_seen_cannot_become_a_step(demonstrated):
    examples, library, session = demonstrated
    with pytest.raises(ValueError, match="never saw: perceive it first"):
        demonstrated_task("demo", session.actions, library, examples / "t.json", {})


def test_a_look_pressed_where_the_target_is_in_view_stays_where_it_was_pressed(demonstrated):
    """A perceive that saw the plate mid-carry is the plate's look: nothing added first."""
    examples, library, session = demonstrated
    grasp, place = session.actions
    at = np.array(session.sightings["stack_plate#20"])
    look = DemoAction("perceive", types=("stack_plate",), world_T_tcp=at, seen=("stack_plate#20",))
    task = demonstrated_task("demo", [grasp, look, place], library, examples / "t.json",
                             session.sightings)  # fmt: skip
    steps = task.document["steps"]
    assert [s["type"] for s in steps] == ["Move", "Perceive", "Grasp", "Move", "Perceive",
                                          "Place"]  # fmt: skip
    assert steps[1]["objects"] == ["wafer_tray#1"] and steps[4]["objects"] == ["stack_plate#20"]
    assert steps[3]["name"] == "look 1" and len(task.added) == 1


@pytest.fixture(scope="module")
def script_file(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("teach_cli_no_survey")
    examples = copy_examples(tmp)
    cell, _ = sim_cell(examples)
    try:
        script = pick_place_demo(
            cell, "wafer_tray#1", "stack_plate#20", TAUGHT_GRASP, TAUGHT_PLACE,
            survey=False, look_while_carrying=True,
        ).write(tmp / "demo.jsonl")  # fmt: skip
    finally:
        cell.close()
    return examples, script


def teach(examples, script, task, *extra: str):
    return runner.invoke(
        app,
        ["teach", "--cell", str(examples / "cells" / "sim_panda.json"),
         "--objects", str(examples / "objects" / "trays.json"),
         "--input", f"script:{script}", "--task-out", str(task), *extra],
    )  # fmt: skip


def test_pbd_teach_dry_runs_the_task_it_wrote(script_file):
    examples, script = script_file
    task = examples / "demonstrated.json"
    result = teach(examples, script, task)
    assert result.exit_code == 0, result.output
    assert f"task written: {task}" in result.output
    assert "added first look 1: wafer_tray#1" in result.output
    assert "dry run: ran to the end" in result.output


def test_a_dry_run_that_cannot_happen_leaves_the_demonstration_unfinished(script_file):
    examples, script = script_file
    task = examples / "unchecked.json"
    result = teach(examples, script, task, "--dry-run-cell",
                   str(examples / "cells" / "franka_fr3.json"))  # fmt: skip
    assert result.exit_code == 1
    assert "not a simulated one" in result.output and task.is_file()
