"""``pbd calibrate hand-eye`` on the sim cell with a deliberately wrong mount in the file.

The sim renders from the true mount (``sim.camera_mount``) while the file states one
8 mm and 2° off; the command drives the arm through views of the board lying in the
scene (``sim.board``) and must write the true mount back, after which the wafer-tray
task, which fails with the wrong mount, succeeds.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from examples_copy import copy_examples_to
from typer.testing import CliRunner

from pbd.cli import app
from pbd.dsl.cell import CellFile
from pbd.geometry import axis_angle, matrix_to_quat, rotation_angle, transform

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
TRUE_MOUNT = transform(None, (0.06, 0.0, 0.03))  # the example cell's mount
WRONG_MOUNT = TRUE_MOUNT @ transform(
    axis_angle([1.0, 1.0, 0.5], np.radians(2.0)), (0.0048, -0.0064, 0.0)
)
# The camera 0.42 m above the board, looking down (the mount of the file, IK offline).
CALIBRATE_JOINTS = [0.1225, -0.1904, 0.7581, -2.1749, 0.1458, 2.0316, 1.5917]
BOARD = {
    "first_id": 100,  # clear of the trays' ids
    "pose": {
        "frame": "world",
        "position": {"x": 0.26, "y": 0.27, "z": 0.0},  # beside the stack plate
        "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
    },
}


def _pose(frame: str, m: np.ndarray) -> dict:
    x, y, z, w = matrix_to_quat(m[:3, :3])
    p = m[:3, 3]
    return {
        "frame": frame,
        "position": {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])},
        "orientation": {"x": x, "y": y, "z": z, "w": w},
    }


def _invoke(*args: str | Path):
    result = CliRunner().invoke(app, [str(a) for a in args])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    return result


@pytest.fixture(scope="module")
def examples(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("hand_eye") / "examples"
    copy_examples_to(root)
    cell = root / "cells" / "sim_panda.json"
    data = json.loads(cell.read_text())
    data["camera"]["mount"] = _pose("tool", WRONG_MOUNT)
    data["sim"]["camera_mount"] = _pose("tool", TRUE_MOUNT)
    data["sim"]["board"] = BOARD
    data["configurations"] = {"calibrate": {"joints": CALIBRATE_JOINTS}}
    cell.write_text(json.dumps(data, indent=2) + "\n")
    (root / "cells" / "wrong_mount.json").write_text(cell.read_text())
    return root


@pytest.fixture(scope="module")
def calibrated(examples: Path):
    cell = examples / "cells" / "sim_panda.json"
    pairs = examples / "pairs"
    result = _invoke(
        "calibrate", "hand-eye", "--cell", cell, "--start", "calibrate", "--views", "10",
        "--save-pairs", pairs, "--json",
    )  # fmt: skip
    return result, cell, pairs


def _mount_error(mount: np.ndarray) -> tuple[float, float]:
    return (
        float(np.linalg.norm(mount[:3, 3] - TRUE_MOUNT[:3, 3])) * 1e3,
        float(np.degrees(rotation_angle(mount[:3, :3], TRUE_MOUNT[:3, :3]))),
    )


def test_the_true_mount_is_recovered_and_written_into_the_file(calibrated, examples) -> None:
    result, cell, _ = calibrated
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["written"] == str(cell)
    assert report["change_mm"] > 7.0 and report["change_deg"] > 1.9
    assert report["residual_mm"] == min(m["residual_mm"] for m in report["methods"].values())
    assert "board seen from the start" in result.stderr  # progress goes to stderr
    written = CellFile.model_validate_json(cell.read_text())
    mm, deg = _mount_error(written.camera.mount.matrix())
    assert mm <= 1.0 and deg <= 0.1
    provenance = written.camera.mount_calibration
    assert provenance is not None and provenance.method == report["method"]
    assert provenance.pairs == report["pairs"] >= 8 and provenance.residual_mm < 0.2
    # Every byte outside camera.mount (and the new mount_calibration) is as it was.
    before = (examples / "cells" / "wrong_mount.json").read_text()
    head = before[: before.index('"mount": {')]
    tail = before[before.index('\n  },\n  "gripper"') :]
    after = cell.read_text()
    assert after.startswith(head) and after.endswith(tail)


def _true_errors(report: Path) -> list[float]:
    placements = json.loads(report.read_text())["placements"]
    return [p["true_error_m"] for p in placements if p["true_error_m"] is not None]


def test_the_trays_land_where_meant_after_and_not_before(calibrated, examples, tmp_path) -> None:
    """With the wrong mount the first tray lands far from its plate in the simulator's
    truth (18 mm): the camera sees its own mount error no better than it sees anything,
    so the run may even report it placed (its checks compare sightings taken through the
    same wrong mount). Calibrated, the task succeeds and every tray lands within 2 mm."""
    _, cell, _ = calibrated
    task = examples / "wafer_tray_stacking.json"
    wrong, right = tmp_path / "wrong.json", tmp_path / "right.json"
    before = _invoke("run", task, "--cell", examples / "cells" / "wrong_mount.json",
                     "--json", wrong)  # fmt: skip
    assert before.exit_code == 1 or max(_true_errors(wrong)) > 0.005, before.output
    after = _invoke("run", task, "--cell", cell, "--json", right)
    assert after.exit_code == 0, after.output
    assert "SUCCESS" in after.stdout and "3 placement(s)" in after.stdout
    assert len(_true_errors(right)) == 3 and max(_true_errors(right)) < 0.002


def test_recorded_pairs_give_the_same_mount_and_a_dry_run_writes_nothing(calibrated) -> None:
    first, cell, pairs = calibrated
    text = cell.read_bytes()
    again = _invoke("calibrate", "hand-eye", "--cell", cell, "--pairs", pairs, "--dry-run",
                    "--json")  # fmt: skip
    assert again.exit_code == 0, again.output
    report = json.loads(again.stdout)
    assert report["written"] is None and cell.read_bytes() == text
    assert np.allclose(report["flange_T_camera"], json.loads(first.stdout)["flange_T_camera"])


def _subset(pairs: Path, folder: Path, count: int) -> dict:
    """A pairs folder of the first ``count`` recorded views; its pairs.json document."""
    folder.mkdir()
    doc = json.loads((pairs / "pairs.json").read_text())
    doc["pairs"] = doc["pairs"][:count]
    for entry in doc["pairs"]:
        shutil.copy(pairs / entry["image"], folder / entry["image"])
    (folder / "pairs.json").write_text(json.dumps(doc))
    return doc


def test_refusals_leave_the_file_untouched(calibrated, tmp_path: Path) -> None:
    _, cell, pairs = calibrated
    text = cell.read_bytes()
    _subset(pairs, tmp_path / "four", 4)
    strict = _invoke("calibrate", "hand-eye", "--cell", cell, "--pairs", tmp_path / "four",
                     "--max-residual", "0.001")  # fmt: skip
    assert strict.exit_code == 1 and "above 0.001 mm" in strict.stderr
    few = tmp_path / "few"
    doc = _subset(pairs, few, 2)
    too_few = _invoke("calibrate", "hand-eye", "--cell", cell, "--pairs", few)
    assert too_few.exit_code == 1 and "at least 3" in too_few.stderr
    doc["pairs"][1]["base_T_flange"]["orientation"]["w"] = 3.0
    del doc["pairs"][0]["image"]
    (few / "pairs.json").write_text(json.dumps(doc))
    bad = _invoke("calibrate", "hand-eye", "--cell", cell, "--pairs", few)
    assert bad.exit_code == 1
    assert "/pairs/0/image: expected an image path" in bad.stderr
    assert "/pairs/1/base_T_flange/orientation: expected a unit quaternion" in bad.stderr
    missing = _invoke("calibrate", "hand-eye", "--cell", cell, "--pairs", tmp_path / "none")
    assert missing.exit_code == 2
    assert cell.read_bytes() == text


def test_a_board_out_of_view_is_refused(examples: Path) -> None:
    cell = examples / "cells" / "no_board.json"
    data = json.loads((examples / "cells" / "wrong_mount.json").read_text())
    del data["sim"]["board"]
    cell.write_text(json.dumps(data, indent=2))
    text = cell.read_bytes()
    result = _invoke("calibrate", "hand-eye", "--cell", cell, "--views", "4")
    assert result.exit_code == 1
    assert "the board is not seen from the arm's starting pose" in result.stderr
    assert cell.read_bytes() == text
