"""``pbd perceive``: the simulated camera's frame, an image file, and the usage errors."""

from __future__ import annotations

import json
from pathlib import Path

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
