"""``pbd perceive``: the simulated camera's frame, an image file, and the usage errors."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
from typer.testing import CliRunner

from pbd.cli import app

REPO = Path(__file__).resolve().parents[1]
CELL = REPO / "examples" / "cells" / "sim_panda.json"
runner = CliRunner()


def _objects(output: str) -> dict[str, dict]:
    return {o["instance_id"]: o for o in json.loads(output)["objects"]}


def test_simulated_frame_and_the_same_frame_from_a_file_agree(tmp_path: Path) -> None:
    frame = tmp_path / "frame.png"
    sim = runner.invoke(
        app, ["perceive", "--cell", str(CELL), "--json", "--save-image", str(frame)]
    )
    assert sim.exit_code == 0, sim.output
    found = _objects(sim.stdout)
    assert {"wafer_tray#1", "wafer_tray#2"} <= set(found)
    pos = found["wafer_tray#1"]["world_T_object"]["position"]
    assert abs(pos["x"] - 0.52) < 1e-3 and abs(pos["y"] + 0.08) < 1e-3  # the cell's true pose
    again = runner.invoke(app, ["perceive", "--cell", str(CELL), "--frame", str(frame), "--json"])
    assert again.exit_code == 0, again.output
    assert _objects(again.stdout).keys() == found.keys()


def test_text_output_names_instances() -> None:
    result = runner.invoke(app, ["perceive", "--cell", str(CELL)])
    assert result.exit_code == 0
    assert "wafer_tray#1" in result.output and "reprojection" in result.output


def test_usage_errors_exit_2(tmp_path: Path) -> None:
    not_image = tmp_path / "x.png"
    not_image.write_text("not an image")
    cases = [
        ["--cell", str(tmp_path / "none.json")],
        ["--cell", str(CELL), "--frame", str(not_image)],
        ["--cell", str(CELL), "--frame", str(not_image), "--camera", "0"],
    ]
    for args in cases:
        result = runner.invoke(app, ["perceive", *args])
        assert result.exit_code == 2, (args, result.output)
        assert "Traceback" not in result.output


def test_looking_from_a_task_pose_sees_what_home_does_not(tmp_path: Path) -> None:
    """Home sees two trays; the stacking task's survey pose sees every object."""
    home = runner.invoke(app, ["perceive", "--cell", str(CELL), "--json"])
    task = REPO / "examples" / "wafer_tray_stacking.json"
    survey = runner.invoke(
        app, ["perceive", "--cell", str(CELL), "--task", str(task), "--from", "survey", "--json"]
    )
    assert survey.exit_code == 0, survey.output
    doc = json.loads(survey.stdout)
    assert doc["source"] == "sim_panda camera from pose survey"
    assert set(_objects(survey.stdout)) == {
        "wafer_tray#1", "wafer_tray#2", "wafer_tray#3", "stack_plate#20", "inspection_fixture#30"
    }  # fmt: skip
    assert set(_objects(survey.stdout)) > set(_objects(home.stdout))
    # the camera is where the survey pose (0.45, 0.05, 0.62) and the mount put it
    cam = doc["world_T_camera"]["position"]
    assert abs(cam["x"] - 0.45 - 0.04) < 0.01 and abs(cam["z"] - 0.69) < 0.01
    xyz = runner.invoke(app, ["perceive", "--cell", str(CELL), "--from", "0.45,0.05,0.62"])
    assert xyz.exit_code == 0 and "from (0.45, 0.05, 0.62) m looking down:" in xyz.stdout
    assert "camera at (+0.49" in xyz.stdout and "stack_plate#20" in xyz.stdout


def test_configuration_and_the_drawn_image(tmp_path: Path) -> None:
    drawn = tmp_path / "seen.png"
    result = runner.invoke(
        app, ["perceive", "--cell", str(CELL), "--configuration", "home", "--image", str(drawn)]
    )
    assert result.exit_code == 0, result.output
    assert "sim_panda camera from configuration home:" in result.stdout
    assert result.stderr == f"wrote the image: {drawn}\n"
    image = cv2.imread(str(drawn), cv2.IMREAD_COLOR)
    assert image.shape == (480, 640, 3)
    green = (image[:, :, 1] > 150) & (image[:, :, 0] < 120) & (image[:, :, 2] < 120)
    assert green.sum() > 200  # the tag outlines (the render itself is grey)


def test_viewpoint_usage_errors_exit_2(tmp_path: Path) -> None:
    task = REPO / "examples" / "wafer_tray_stacking.json"
    frame = tmp_path / "f.png"
    cv2.imwrite(str(frame), np.zeros((480, 640), np.uint8))
    cases = [
        (["--from", "survey"], "pose name with --task FILE"),
        (["--from", "nowhere", "--task", str(task)], "its poses: survey"),
        (["--configuration", "nope"], "known: home"),
        (["--from", "0.4,0,0.5", "--configuration", "home"], "not both"),
        (["--from", "0.4,0,0.5", "--frame", str(frame)], "look through its camera"),
    ]
    for args, words in cases:
        result = runner.invoke(app, ["perceive", "--cell", str(CELL), *args])
        assert result.exit_code == 2, (args, result.output)
        assert words in result.stderr, (args, result.stderr)


def test_an_unreachable_viewpoint_fails_with_exit_1() -> None:
    result = runner.invoke(app, ["perceive", "--cell", str(CELL), "--from", "3,0,0.5"])
    assert result.exit_code == 1, result.output
    assert result.stderr.startswith("error: the arm")
