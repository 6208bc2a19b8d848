"""Short certification tasks derived from the shipped examples (one tray onto the plate).

A wafer-stacking trial costs seconds; these trials grasp and place one tray, so a
handful of them keeps the suite fast. The fragile variant is the same task with the
tray's taught contact-pressure window narrowed to ±3 % of what 5 N gives, so a
gripper whose force is a few percent off fails it at the Grasp step.
"""

from __future__ import annotations

import json
from pathlib import Path

from examples_copy import copy_examples_to

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = REPO / "examples"
GRASP_POINTER = "/steps/2"
"""The Grasp step of :data:`ONE_TRAY`."""

ONE_TRAY = {
    "$schema": "../schemas/task.schema.json",
    "schema_version": 1,
    "kind": "task",
    "name": "one_tray",
    "objects": [{"include": "objects/trays.json"}],
    "poses": {
        "survey": {
            "frame": "world",
            "position": {"x": 0.45, "y": 0.05, "z": 0.62},
            "orientation": {"x": 1.0, "y": 0.0, "z": 0.0, "w": 0.0},
        }
    },
    "steps": [
        {"type": "Move", "name": "rise to the survey pose", "to": "survey"},
        {"type": "Perceive", "objects": ["wafer_tray", "stack_plate"]},
        {"type": "Grasp", "name": "grasp the tray", "object": "wafer_tray#1"},
        {"type": "Place", "object": "wafer_tray#1", "on": "stack_plate"},
    ],
}


def one_tray_examples(dest: Path, *, fragile: bool = False) -> tuple[Path, Path]:
    """(task, cell) of the one-tray task in a private copy of ``examples/``: the cell
    holds tray #1 and the plate only."""
    root = dest / ("fragile" if fragile else "robust")
    copy_examples_to(root)
    task = root / "one_tray.json"
    task.write_text(json.dumps(ONE_TRAY, indent=2) + "\n", encoding="utf-8")
    cell = root / "cells" / "sim_panda.json"
    data = json.loads(cell.read_text(encoding="utf-8"))
    data["scene"]["instances"] = [
        i for i in data["scene"]["instances"] if (i["type"], i["tag_id"]) in
        {("wafer_tray", 1), ("stack_plate", 20)}
    ]  # fmt: skip
    cell.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    if fragile:
        trays = root / "objects" / "trays.json"
        lib = json.loads(trays.read_text(encoding="utf-8"))
        tray = next(o for o in lib["objects"] if o["name"] == "wafer_tray")
        tray["grasp"]["pressure"] = {"min": 32500.0, "max": 34500.0}
        trays.write_text(json.dumps(lib, indent=2) + "\n", encoding="utf-8")
    return task, cell


def gated_trial(gate: str, job):
    """Run ``job`` once the test lets it: connect to the test's socket at ``gate``, say
    this worker's pid and wait for the answer, so the test knows a worker is inside a
    trial however fast the machine (a pool worker's picklable runner)."""
    import os
    import socket

    from pbd.certify.trial import run_trial

    with socket.socket(socket.AF_UNIX) as test:
        test.connect(gate)
        test.sendall(f"{os.getpid()}\n".encode())
        test.recv(1)  # the go (or the test gone)
    return run_trial(job)
