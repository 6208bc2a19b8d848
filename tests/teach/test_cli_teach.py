"""``pbd teach`` and ``pbd teach replay`` from the command line: results and exit codes."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from pbd.cli import app

from .helpers import SURVEY, TAUGHT_GRASP, DemoScript, copy_examples, sim_cell, tray_demo

runner = CliRunner()


@pytest.fixture(scope="module")
def scripted(tmp_path_factory):
    """A grasp-only demonstration run through the CLI, recorded."""
    tmp = tmp_path_factory.mktemp("cli")
    examples = copy_examples(tmp)
    cell, _ = sim_cell(examples)
    try:
        script = tray_demo(cell, place=False).write(tmp / "demo.jsonl")
    finally:
        cell.close()
    result = runner.invoke(
        app,
        [
            "teach",
            "--cell", str(examples / "cells" / "sim_panda.json"),
            "--objects", str(examples / "objects" / "trays.json"),
            "--input", f"script:{script}",
            "--record", str(tmp / "demo.mcap"),
            "--task-out", str(examples / "demo_task.json"),
            "--demonstration", "cli-demo",
            "--json",
        ],
    )  # fmt: skip
    return tmp, examples, result


def test_scripted_session_saves_the_grasp_and_writes_the_task(scripted):
    _, examples, result = scripted
    assert result.exit_code == 0, result.output
    report = json.loads(result.output[result.output.index("{") :])
    assert report["missing"] == ["pre_place", "place", "post_place"]
    assert [a["kind"] for a in report["actions"]] == ["perceive", "grasp"]
    lib = json.loads((examples / "objects" / "trays.json").read_text())
    tray = next(o for o in lib["objects"] if o["name"] == "wafer_tray")
    assert tray["provenance"]["demonstration"] == "cli-demo"
    assert tray["grasp"]["pre_grasp"]["position"]["z"] == pytest.approx(0.09, abs=1e-3)
    task = json.loads((examples / "demo_task.json").read_text())
    assert [s["type"] for s in task["steps"]] == ["Move", "Perceive", "Grasp"]
    assert task["objects"] == [{"include": "objects/trays.json"}]


def test_replay_summary_lists_every_stream(scripted):
    tmp, _, _ = scripted
    result = runner.invoke(app, ["teach", "replay", str(tmp / "demo.mcap"), "--summary"])
    assert result.exit_code == 0, result.output
    info = json.loads(result.output)
    assert info["complete"] is True
    assert info["metadata"]["demonstration"] == "cli-demo"
    for topic in (
        "/joint_states",
        "/tcp_pose",
        "/gripper/joint_states",
        "/tactile/pressure",
        "/detections",
        "/teach/keyframes",
        "/teach/events",
    ):
        assert info["topics"][topic] > 0, topic


def test_usage_errors_exit_2(tmp_path):
    examples = copy_examples(tmp_path)
    cell = str(examples / "cells" / "sim_panda.json")
    lib = str(examples / "objects" / "trays.json")
    cases = [
        (["teach"], "needs --cell CELL and --objects LIB"),
        (["teach", "--cell", "nope.json", "--objects", lib], "nope.json: no such file"),
        (["teach", "--cell", cell, "--objects", lib, "--input", "joystick"], "--input 'joystick'"),
        (["teach", "--cell", cell, "--objects", lib, "--input", "keyboard"], "needs a terminal"),
        (["teach", "--cell", cell, "--objects", lib, "--input", "udp://x:y"], "udp://HOST:PORT"),
        (["teach", "replay", "missing.mcap"], "missing.mcap: no such file"),
    ]
    for args, message in cases:
        result = runner.invoke(app, args)
        assert result.exit_code == 2, (args, result.output)
        assert message in result.output, (args, result.output)
        assert "Traceback" not in result.output


def test_bad_files_exit_1_with_one_line(tmp_path):
    examples = copy_examples(tmp_path)
    cell = str(examples / "cells" / "sim_panda.json")
    lib = examples / "objects" / "trays.json"
    script = tmp_path / "bad.jsonl"
    script.write_text('{"t": 0, "clutch": "yes"}\n')
    result = runner.invoke(
        app, ["teach", "--cell", cell, "--objects", str(lib), "--input", f"script:{script}"]
    )
    assert result.exit_code == 1
    assert "bad.jsonl:1.clutch: expected true or false" in result.output
    broken = tmp_path / "broken.json"
    broken.write_text('{"schema_version": 1, "kind": "objects", "objects": []}')
    result = runner.invoke(app, ["teach", "--cell", cell, "--objects", str(broken)])
    assert result.exit_code == 1 and "broken.json" in result.output
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(b"not an mcap file at all")
    result = runner.invoke(app, ["teach", "replay", str(garbage), "--summary"])
    assert result.exit_code == 1 and "no messages" in result.output


def test_quitting_with_keyframes_missing_says_nothing_was_saved(tmp_path):
    examples = copy_examples(tmp_path)
    cell, _ = sim_cell(examples)
    try:
        script = DemoScript(cell.arm.tcp_pose())
        script.clutch(True)
        script.move_tcp(SURVEY, speed=0.12, settle=0.4)
        script.press("perceive")
        script.move_tcp(cell.truth.pose("wafer_tray#1") @ TAUGHT_GRASP["pre_grasp"], speed=0.1)
        script.press("pre_grasp")
        path = script.write(tmp_path / "half.jsonl")
    finally:
        cell.close()
    library = examples / "objects" / "trays.json"
    before = library.read_text()
    result = runner.invoke(
        app,
        [
            "teach",
            "--cell", str(examples / "cells" / "sim_panda.json"),
            "--objects", str(library),
            "--input", f"script:{path}",
        ],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "nothing saved of the keyframes pre_grasp (grasp, post_grasp," in result.stderr
    assert library.read_text() == before
