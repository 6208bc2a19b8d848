"""The paper's wafer-tray stacking task end to end on franky-sim.

The trays stand in MuJoCo's scene with their AprilTags as textures; the cell's
camera is a MuJoCo camera on the hand, so perception reads pixels of a
renderer that is not pbd's; the Franka Hand grasps them through libfranka's
protocol; the placement error is measured in MuJoCo's physics state, and
every command sent is checked against Franka's published limits.
"""

from __future__ import annotations

import json
import socket
from pathlib import Path

import numpy as np
import pytest
from franky_rig import FrankySim, body_name, scene_command
from mujoco_camera import MujocoHandCamera
from scipy.spatial.transform import Rotation

from pbd import geometry
from pbd.bt.engine import Engine, load_cell
from pbd.cell.franka.limits import LIMITS, command_violations

EXAMPLES = Path(__file__).resolve().parents[3] / "examples"
PLACE_TOLERANCE_M = 0.003


def franka_copy(tmp_path: Path, host: str) -> tuple[Path, Path]:
    """The wafer-tray task and examples/cells/sim_panda.json, the cell on the franka
    backend at ``host``, the trays' place check at this rig's bar (3 mm, not the
    sim cell's 1 mm: the camera is MuJoCo's renderer, the grasp MuJoCo's contacts)."""
    (tmp_path / "objects").mkdir()
    (tmp_path / "tasks").mkdir()
    trays = (EXAMPLES / "objects" / "trays.json").read_text(encoding="utf-8")
    trays = trays.replace('"tolerance": 0.001', f'"tolerance": {PLACE_TOLERANCE_M}')
    (tmp_path / "objects" / "trays.json").write_text(trays, encoding="utf-8")
    for name in ("wafer_tray_stacking.json", "tasks/go_home.json"):
        (tmp_path / name).write_text((EXAMPLES / name).read_text(encoding="utf-8"))
    data = json.loads((EXAMPLES / "cells" / "sim_panda.json").read_text(encoding="utf-8"))
    data.pop("$schema", None)
    data["backend"] = "franka"
    data["franka"] = {"host": host, "realtime": "ignore", "deadline_ms": 1000.0}
    data["gripper"]["max_speed"] = 0.05  # franky-sim's Hand
    data["gripper"]["carry_speed"] = 0.5  # a tray slides 2-4 mm in its fingers at the full limits
    data["objects"] = [{"include": "objects/trays.json"}]
    cell = tmp_path / "cell.json"
    cell.write_text(json.dumps(data), encoding="utf-8")
    return tmp_path / "wafer_tray_stacking.json", cell


def mujoco_poses(host: str) -> dict[str, np.ndarray]:
    """world_T_body of every scene body (MuJoCo's state), at the body's centre."""
    with socket.create_connection((host, 1400), 10.0) as s:
        s.sendall(b"poses\n")
        raw = json.loads(s.makefile().readline())
    out = {}
    for name, (x, y, z, qw, qx, qy, qz) in raw.items():
        out[name] = geometry.transform(Rotation.from_quat([qx, qy, qz, qw]).as_matrix(), (x, y, z))
    return out


def bottom(truth: dict[str, np.ndarray], objects, instance: str) -> np.ndarray:
    """world_T_object (pbd's object frame: the bottom centre) from MuJoCo's body pose."""
    half = objects[instance.split("#")[0]].dimensions.z / 2
    return truth[body_name(instance)] @ geometry.transform(np.eye(3), (0.0, 0.0, -half))


def test_wafer_trays_stacked_through_mujocos_camera(tmp_path):
    sim_cell, objects, _ = load_cell(EXAMPLES / "cells" / "sim_panda.json")
    with FrankySim(scene_command(sim_cell, objects), ready_port=1400) as sim:
        task, cell_path = franka_copy(tmp_path, sim.host)
        engine = Engine.load(task, cell_path, auto_confirm=True)
        with engine:
            engine.cell.camera.source = MujocoHandCamera(sim.host)
            engine.cell.arm.record_commands(True)
            report = engine.run()
            times, dq = engine.cell.arm.recorded_commands()
            truth = mujoco_poses(sim.host)
        placements = engine.ctx.placements
    violations = command_violations(times, dq, LIMITS["fr3"], start_at_rest=False)
    if violations or len(times) < 10_000:
        pytest.fail(f"{len(times)} commands recorded, violations: {violations[:5]}")
    errors = {}
    for p in placements:
        target_T_object = geometry.invert(p.world_T_target) @ p.intended
        meant = bottom(truth, objects, p.target_instance) @ target_T_object
        errors[p.object] = np.linalg.norm(bottom(truth, objects, p.object)[:3, 3] - meant[:3, 3])
    seen = {p.object: p.error_m for p in placements}
    if "the cell failed" in report.failure:
        pytest.fail(report.failure)  # a fault of the cell, not of the task
    if not placements or max(errors.values()) > PLACE_TOLERANCE_M:
        pytest.fail(f"placement errors in MuJoCo: {errors}; the run: {report.failure or 'ok'}")
    assert report.success, f"{report.failure}; in MuJoCo {errors}, seen {seen}"
    assert len(placements) == 3
