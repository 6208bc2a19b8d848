"""Damaged cell files: every one a located error and exit 1, never a crash of ``pbd run``.

Each damage is one edit of ``examples/cells/sim_panda.json``. The first ones made
``pbd run`` die with SIGFPE / SIGSEGV, print a Traceback or hang while ``pbd validate``
passed them; the others were found by setting every number of the cell to extreme
values (0, negative, tiny, huge) and every name to one that does not exist.
"""

from __future__ import annotations

import json
import pkgutil
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import serial.urlhandler
from examples_copy import copy_examples_to
from typer.testing import CliRunner

from pbd.bt.cell_checks import cell_checks
from pbd.bt.engine import load_cell
from pbd.cli import app
from pbd.control.robot import builtin_urdf_path
from pbd.dsl import InvalidFiles, validate_paths
from pbd.dsl.cell import CellFile
from pbd.dsl.cell_limits import SERIAL_URL_SCHEMES, camera_device_problem, device_url_problem

from .helpers import edit, position_of, read

REGISTRATION = {
    "world_T_input": {
        "frame": "world",
        "position": {"x": 0.1, "y": 0.0, "z": 0.0},
        "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
    },
    "residual_rms_m": 0.001,
    "residual_max_m": 0.002,
    "measured": [{"x": 0.0, "y": 0.0, "z": 0.0}, {"x": 1.0, "y": 0.0, "z": 0.0},
                 {"x": 0.0, "y": 1.0, "z": 0.0}],
    "marks": [{"x": -0.15, "y": -0.5, "z": 0.0}, {"x": 1.05, "y": -0.5, "z": 0.0},
              {"x": -0.15, "y": 0.5, "z": 0.0}],
    "taught_at": "2026-12-01T10:00:00Z",
}  # fmt: skip


def _set(doc: Any, pointer: str, value: Any) -> None:
    *parents, last = pointer.strip("/").split("/")
    node = doc
    for part in parents:
        node = node[int(part)] if isinstance(node, list) else node.setdefault(part, {})
    if isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value


def _urdf(root: Path, text: str | None = None) -> str:
    """A URDF next to the cell: the shipped Panda's, or ``text``."""
    target = root / "cells" / "arm.urdf"
    if text is None:
        shutil.copy(builtin_urdf_path("panda"), target)
    else:
        target.write_text(text)
    return "arm.urdf"


# name -> (edits as {pointer: value}, where the error is, its code); a callable value
# is given the examples root and returns the value.
DAMAGES: dict[str, tuple[dict[str, Any], str, str]] = {
    # the four of the issue
    "width-1-sigfpe": ({"/camera/width": 1}, "/camera/width", "value"),
    "height-1-sigsegv": ({"/camera/height": 1}, "/camera/height", "value"),
    "width-2^31-memory": ({"/camera/width": 2**31}, "/camera/width", "value"),
    "blur-1e308-hang": ({"/sim/image_blur_px": 1e308}, "/sim/image_blur_px", "value"),
    # found by extreme values: the camera
    "width-640000-hang": ({"/camera/width": 640000}, "/camera/width", "value"),
    "height-2^63": ({"/camera/height": 2**63}, "/camera/height", "value"),
    "pixels-over-16MP": ({"/camera/width": 8192, "/camera/height": 4096, "/camera/fx": 4000.0},
                         "/camera/height", "value"),
    "fy-1e308-hang": ({"/camera/fy": 1e308}, "/camera/fy", "value"),
    "fx-0": ({"/camera/fx": 0.0}, "/camera/fx", "value"),
    "fov-over-160deg": ({"/camera/fx": 50.0}, "/camera/fx", "value"),
    "fov-under-1deg": ({"/camera/fy": 50000.0}, "/camera/fy", "value"),
    "principal-point-right-of-image": ({"/camera/cx": 700.0}, "/camera/cx", "value"),
    "principal-point-above-image": ({"/camera/cy": -3.0}, "/camera/cy", "value"),
    "distortion-3-terms": ({"/camera/distortion": [0.1, 0.0, 0.0]}, "/camera/distortion",
                           "value"),
    "distortion-k1-huge": ({"/camera/distortion": [1e6, 0.0, 0.0, 0.0, 0.0]},
                           "/camera/distortion", "value"),
    "distortion-p1-huge": ({"/camera/distortion": [0.0, 0.0, 0.5, 0.0]}, "/camera/distortion",
                           "value"),
    "distortion-folds-back": ({"/camera/distortion": [-5.0, 0.0, 0.0, 0.0]},
                              "/camera/distortion", "value"),
    "distortion-rational-folds": ({"/camera/distortion": [0, 0, 0, 0, 0, 5.0, 0, 0]},
                                 "/camera/distortion", "value"),
    "mount-1e308": ({"/camera/mount/position/x": 1e308}, "/camera/mount", "value"),
    "mount-2m-off-the-hand": ({"/camera/mount/position/z": 2.0}, "/camera/mount", "value"),
    "mount-frame-not-the-tool": ({"/camera/mount/frame": "panda_hand"},
                                 "/camera/mount/frame", "value"),
    "camera-device-word": ({"/camera/device": "webcam"}, "/camera/device", "value"),
    # the robot
    "model-pandaa": ({"/robot/model": "pandaa"}, "/robot/model", "robot-model"),
    "model-missing-urdf": ({"/robot/model": "nowhere/arm.urdf"}, "/robot/model", "robot-model"),
    "model-name-too-long": ({"/robot/model": "a" * 5000}, "/robot/model", "robot-model"),
    "model-nul-byte": ({"/robot/model": "arm\u0000.urdf"}, "/robot/model", "robot-model"),
    "model-a-directory": ({"/robot/model": "."}, "/robot/model", "robot-model"),
    "model-urdf-not-xml": ({"/robot/model": lambda r: _urdf(r, "<robot"),
                            "/robot/tcp_frame": "tool"}, "/robot/model", "robot-model"),
    "urdf-without-tcp-frame": ({"/robot/model": lambda r: _urdf(r)}, "/robot/tcp_frame",
                               "robot-frame"),
    "urdf-unknown-tcp-frame": ({"/robot/model": lambda r: _urdf(r), "/robot/tcp_frame": "tool"},
                               "/robot/tcp_frame", "robot-frame"),
    "urdf-unknown-joint": ({"/robot/model": lambda r: _urdf(r), "/robot/tcp_frame": "panda_tcp",
                            "/robot/joints": ["panda_joint1", "elbow"]}, "/robot/joints",
                           "robot-joints"),
    "builtin-other-tcp-frame": ({"/robot/tcp_frame": "panda_link8"}, "/robot/tcp_frame",
                                "robot-frame"),
    "builtin-other-joints": ({"/robot/joints": ["panda_joint1"]}, "/robot/joints",
                             "robot-joints"),
    "home-6-joints": ({"/configurations/home/joints": [0.0, -0.8, 0.0, -2.4, 0.0, 1.6]},
                      "/configurations/home/joints", "joint-count"),
    "home-outside-limits": ({"/configurations/home/joints": [0.0, -0.8, 0.0, 0.5, 0.0, 1.6, 0.8]},
                            "/configurations/home/joints", "joint-limits"),
    "home-1e308": ({"/configurations/home/joints": [1e308, 0, 0, 0, 0, 0, 0]},
                   "/configurations/home/joints", "joint-limits"),
    "base-1e308": ({"/robot/base/position/y": 1e308}, "/robot/base", "value"),
    "base-not-in-world": ({"/robot/base/frame": "table"}, "/robot/base/frame", "frame"),
    # the gripper and the devices
    "gripper-width-huge": ({"/gripper/max_width": 1e308}, "/gripper/max_width", "value"),
    "gripper-speed-0": ({"/gripper/max_speed": 0.0}, "/gripper/max_speed", "value"),
    "gripper-force-negative": ({"/gripper/max_force": -1.0}, "/gripper/max_force", "value"),
    "gripper-url-relative": ({"/gripper/url": "ttyUSB0"}, "/gripper/url", "value"),
    "gripper-url-no-port": ({"/gripper/url": "socket://localhost"}, "/gripper/url", "value"),
    "tactile-url-port-70000": ({"/tactile/url": "socket://127.0.0.1:70000"}, "/tactile/url",
                               "value"),
    "haptic-url-unknown-scheme": ({"/haptic/url": "sockt://127.0.0.1:5000"}, "/haptic/url",
                                  "value"),
    "haptic-url-loop-path": ({"/haptic/url": "loop://dev"}, "/haptic/url", "value"),
    # the scene
    "table-1e308": ({"/scene/table/size_x": 1e308}, "/scene/table/size_x", "value"),
    "table-size-0": ({"/scene/table/size_y": 0.0}, "/scene/table/size_y", "value"),
    "table-centre-far": ({"/scene/table/center_x": 1e6}, "/scene/table/center_x", "value"),
    "instance-1e308": ({"/scene/instances/0/pose/position/x": 1e308}, "/scene/instances/0/pose",
                       "value"),
    "instance-tag-2^31": ({"/scene/instances/0/tag_id": 2**31}, "/scene/instances/0/tag_id",
                          "value"),
    # the simulation
    "control-rate-1e6-hang": ({"/sim/control_rate_hz": 1e6}, "/sim/control_rate_hz", "value"),
    "control-rate-tiny": ({"/sim/control_rate_hz": 1e-300}, "/sim/control_rate_hz", "value"),
    "tick-rate-tiny-hang": ({"/sim/tick_rate_hz": 1e-9}, "/sim/tick_rate_hz", "value"),
    "tick-faster-than-control": ({"/sim/tick_rate_hz": 600.0}, "/sim/tick_rate_hz", "value"),
    "noise-1e6-slow": ({"/sim/image_noise": 1e6}, "/sim/image_noise", "value"),
    "seed-negative": ({"/sim/seed": -1}, "/sim/seed", "value"),
    # registrations
    "registration-rms-above-max": ({"/registrations/vr": dict(REGISTRATION, residual_rms_m=0.01)},
                                   "/registrations/vr/residual_max_m", "value"),
    "registration-marks-on-a-line": ({"/registrations/vr": dict(
        REGISTRATION, marks=[{"x": 0.0, "y": 0.0, "z": 0.0}, {"x": 0.5, "y": 0.0, "z": 0.0},
                             {"x": 1.0, "y": 0.001, "z": 0.0}])}, "/registrations/vr/marks",
        "value"),
    "registration-touch-1e308": ({"/registrations/vr": dict(
        REGISTRATION, measured=[{"x": 1e308, "y": 0.0, "z": 0.0}, *REGISTRATION["measured"][1:]]
    )}, "/registrations/vr/measured/0", "value"),
    "registration-time-not-iso": ({"/registrations/vr": dict(REGISTRATION, taught_at="monday")},
                                  "/registrations/vr/taught_at", "value"),
    "registration-not-in-world": ({"/registrations/vr": dict(REGISTRATION, world_T_input=dict(
        REGISTRATION["world_T_input"], frame="tracker"))},
        "/registrations/vr/world_T_input/frame", "frame"),
}  # fmt: skip

HEADLINE = ["width-1-sigfpe", "height-1-sigsegv", "width-2^31-memory", "blur-1e308-hang"]


def _damaged(examples: Path, name: str) -> Path:
    edits, _, _ = DAMAGES[name]
    cell = examples / "cells" / "sim_panda.json"

    def change(doc: Any) -> None:
        for pointer, value in edits.items():
            _set(doc, pointer, value(examples) if callable(value) else value)

    return edit(cell, change)


def _errors(cell: Path) -> list:
    reports = validate_paths([cell], extra_checks=[cell_checks(cell)])
    return [d for r in reports for d in r.diagnostics if d.severity == "error"]


def test_the_example_cells_are_valid_under_the_new_ranges():
    for cell in sorted((Path(__file__).resolve().parents[2] / "examples" / "cells").glob("*.json")):
        assert _errors(cell) == [], cell


@pytest.mark.parametrize("name", sorted(DAMAGES))
def test_a_damaged_cell_is_one_located_error(examples, name):
    _, pointer, code = DAMAGES[name]
    cell = _damaged(examples, name)
    errors = _errors(cell)
    assert [(d.code, d.pointer) for d in errors] == [(code, pointer)], errors
    d = errors[0]
    assert Path(d.file) == cell
    text = cell.read_text()
    key = pointer.rsplit("/", 1)[-1]
    if f'"{key}"' in text and not key.isdigit():  # the error sits at the key it is about
        assert text.splitlines()[d.line - 1][d.column - 1 :].startswith(f'"{key}"'), d


@pytest.mark.parametrize("name", sorted(DAMAGES))
def test_pbd_validate_exits_1_and_prints_the_location(examples, name):
    _, pointer, code = DAMAGES[name]
    cell = _damaged(examples, name)
    result = CliRunner().invoke(app, ["validate", str(cell)])
    assert result.exit_code == 1, result.stdout
    assert f"error[{code}]" in result.stdout and f"(at {pointer})" in result.stdout
    assert result.stdout.startswith(f"{cell}:")


def test_validate_task_with_the_cell_and_load_cell_report_the_robot_too(examples):
    cell = _damaged(examples, "model-pandaa")
    task = examples / "wafer_tray_stacking.json"
    result = CliRunner().invoke(app, ["validate", str(task), "--cell", str(cell)])
    assert result.exit_code == 1
    line, column = position_of(cell.read_text(), '"model"')
    assert (
        f"{cell}:{line}:{column}: error[robot-model]: robot model 'pandaa' is neither a "
        "built-in robot (panda, ur5e) nor a URDF file (a path relative to the cell file) "
        "(did you mean 'panda'?) (at /robot/model)"
    ) in result.stdout.splitlines()
    with pytest.raises(InvalidFiles) as caught:
        load_cell(cell)
    assert [d.code for r in caught.value.reports for d in r.diagnostics] == ["robot-model"]


def test_a_urdf_cell_with_its_frames_and_joints_validates(examples):
    def use_urdf(doc: Any) -> None:
        doc["robot"].update(
            model=_urdf(examples),
            tcp_frame="panda_tcp",
            joints=[f"panda_joint{i}" for i in range(1, 8)],
        )
        doc["configurations"] = {"home": {"joints": [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]}}

    cell = edit(examples / "cells" / "sim_panda.json", use_urdf)
    assert _errors(cell) == []
    cell_file, _, _ = load_cell(cell)
    assert cell_file.robot.model == "arm.urdf"


@pytest.mark.parametrize(
    "url",
    ["/dev/ttyACM0", "/dev/pts/3", "socket://127.0.0.1:5000", "socket://[::1]:5000",
     "socket://gripper.local:502?logging=debug", "rfc2217://localhost:7000?ign_set_control",
     "loop://", "loop://?logging=debug", "spy:///dev/ttyUSB0", "hwgrep://0483:5740",
     "alt:///dev/ttyUSB0?class=PosixPollSerial"],
)  # fmt: skip
def test_device_urls_the_device_layer_opens_are_accepted(url):
    assert device_url_problem(url) is None


@pytest.mark.parametrize("device", ["0", "12", "/dev/video0", "rtsp://10.0.0.5/stream"])
def test_camera_devices_opencv_opens_are_accepted(device):
    assert camera_device_problem(device) is None


def test_the_url_schemes_are_pyserials_handlers():
    handlers = {
        m.name.removeprefix("protocol_")
        for m in pkgutil.iter_modules(serial.urlhandler.__path__)
        if m.name.startswith("protocol_")
    }
    assert set(SERIAL_URL_SCHEMES) == handlers


def test_nan_and_infinity_are_rejected_by_the_model_too():
    """JSON has no NaN, but an embedding application validates Python values."""
    doc = read(Path(__file__).resolve().parents[2] / "examples" / "cells" / "sim_panda.json")
    for pointer in ("/camera/fx", "/camera/cx", "/scene/table/center_y", "/sim/image_noise",
                    "/camera/mount/position/x", "/robot/base/position/z"):  # fmt: skip
        for bad in (float("nan"), float("inf"), float("-inf")):
            damaged = json.loads(json.dumps(doc))
            _set(damaged, pointer, bad)
            with pytest.raises(ValueError, match=pointer.split("/")[2]):
                CellFile.model_validate(damaged)


# -- the console scripts, in their own processes: no signal, no Traceback, no hang ---------


def _pbd(*args: str | Path) -> subprocess.CompletedProcess:
    script = Path(sys.executable).with_name("pbd")
    return subprocess.run(
        [str(script), *map(str, args)], capture_output=True, text=True, timeout=120
    )


def test_pbd_validate_console_script_on_every_damaged_cell(tmp_path):
    cells = []
    for name in sorted(DAMAGES):
        root = tmp_path / name.replace("^", "_")
        copy_examples_to(root)
        cells.append(_damaged(root, name))
    proc = _pbd("validate", *cells)
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stdout + proc.stderr
    pointers = {line.rsplit("(at ", 1)[-1].rstrip(")") for line in proc.stdout.splitlines()}
    assert pointers == {pointer for _, pointer, _ in DAMAGES.values()}
    assert f"{len(DAMAGES)} invalid" in proc.stderr


@pytest.mark.parametrize("name", HEADLINE)
def test_pbd_run_on_a_damaged_cell_exits_1_with_the_location(examples, name):
    _, pointer, _ = DAMAGES[name]
    cell = _damaged(examples, name)
    proc = _pbd("run", examples / "wafer_tray_stacking.json", "--cell", cell)
    assert proc.returncode == 1, (proc.returncode, proc.stderr[-2000:])
    assert "Traceback" not in proc.stdout + proc.stderr
    assert f"{cell}:" in proc.stderr and f"(at {pointer})" in proc.stderr
