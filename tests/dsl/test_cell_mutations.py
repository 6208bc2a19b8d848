"""Property: any numbers in a cell file either give located errors or a cell that runs.

The numbers of ``examples/cells/sim_panda.json`` (with a home configuration, a
lens distortion and a registration added, so every numeric field is present)
are replaced at random: extreme values (0, negative, tiny, huge, 2^31, 2^63, NaN,
infinity), scalings of the value by powers of ten, and small nudges. Validation
(``pbd validate CELL``'s path, the robot checks included) must never raise and
must locate every finding. Every mutant that validates is then built with
``build_sim_cell`` and renders and perceives one camera frame and steps the
control loop for one tick, in one child process, since the failures this guards
against were signals (SIGFPE, SIGSEGV), not exceptions.
"""

from __future__ import annotations

import contextlib
import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pbd.bt.cell_checks import cell_checks
from pbd.dsl import validate_paths
from pbd.dsl.cell import CellFile

from .helpers import copy_examples, read
from .test_cell_ranges import REGISTRATION
from .test_mutations import _assert_located

EXTREMES = [0, -1, 1, 0.0, -0.0, -1.0, 5e-324, 1e-300, 1e308, -1e308, 2**31, 2**63, -(2**63),
            math.nan, math.inf, -math.inf]  # fmt: skip
SCALES = [1e-6, 1e-3, 0.1, 0.5, 0.9, 1.1, 2.0, 10.0, 1e3, 1e6, -1.0]

# Builds, renders and perceives one frame and runs one tick of every cell named on stdin.
WORKER = """
import sys
from pathlib import Path
from pbd.bt.engine import load_cell
from pbd.cell.perception import CellPerception
from pbd.cell.cell_file import tag_table
from pbd.cell.registry import open_cell
for line in sys.stdin:
    path = Path(line.strip())
    print("start", path, flush=True)
    cell_file, objects, _ = load_cell(path)
    cell = open_cell(cell_file, objects, path.parent)
    CellPerception(cell.camera, tag_table(objects)).observe()
    cell.clock.wait(1.0 / cell_file.sim.tick_rate_hz)
    cell.close()
    print("ok", path, flush=True)
"""


def _base(examples: Path) -> dict:
    doc = read(examples / "cells" / "sim_panda.json")
    doc["configurations"] = {"home": {"joints": [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]}}
    doc["camera"]["distortion"] = [-0.05, 0.01, 0.0005, -0.0003, 0.0]
    doc["registrations"] = {"vr": json.loads(json.dumps(REGISTRATION))}
    return doc


def _numbers(node: Any, out: list) -> list:
    """Every (container, key) holding a number (not a boolean), depth first."""
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for key, value in items:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            out.append((node, key))
        elif isinstance(value, (dict, list)):
            _numbers(value, out)
    return out


def _value(data: st.DataObject, old: float) -> float:
    how = data.draw(st.sampled_from(["extreme", "scale", "nudge", "integer"]))
    if how == "extreme":
        return data.draw(st.sampled_from(EXTREMES))
    if how == "scale":
        new = (old or 1.0) * data.draw(st.sampled_from(SCALES))
        return int(new) if isinstance(old, int) and abs(new) < 2**64 else new
    if how == "nudge":
        return old + data.draw(st.floats(-2.0, 2.0))
    return data.draw(st.integers(-(2**64), 2**64))


def _mutant(data: st.DataObject, base: dict) -> dict:
    doc = json.loads(json.dumps(base))
    if data.draw(st.booleans()):
        doc["camera"]["distortion"] = []  # the fast distortion-free renderer path too
    slots = _numbers(doc, [])
    for _ in range(data.draw(st.integers(1, 3))):
        container, key = data.draw(st.sampled_from(slots))
        container[key] = _value(data, container[key])
    return doc


def test_mutated_numbers_validate_with_located_errors_or_build_and_render(tmp_path):
    examples = copy_examples(tmp_path)
    base = _base(examples)
    valid: list[Path] = []

    @settings(
        max_examples=60,
        deadline=None,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )
    @given(data=st.data())
    def mutate(data: st.DataObject) -> None:
        doc = _mutant(data, base)
        with contextlib.suppress(ValueError):  # what an embedding application does
            CellFile.model_validate(doc)
        path = examples / "cells" / f"_mutant{len(valid)}.json"
        path.write_text(json.dumps(doc, indent=2), encoding="utf-8")  # NaN, inf: invalid JSON
        reports = validate_paths([path], extra_checks=[cell_checks(path)])
        for report in reports:
            _assert_located(Path(report.file), report)
        if all(r.valid for r in reports):
            valid.append(path)

    mutate()
    assert valid, "no mutant validated: the strategy only makes broken cells"
    proc = subprocess.run(
        [sys.executable, "-c", WORKER],
        input="".join(f"{p}\n" for p in valid),
        capture_output=True,
        text=True,
        timeout=300,
    )
    started = [ln.split(" ", 1)[1] for ln in proc.stdout.splitlines() if ln.startswith("start")]
    crashed = started[-1] if started else None
    mutant = Path(crashed).read_text() if crashed else ""
    assert proc.returncode == 0, (proc.returncode, crashed, mutant, proc.stderr[-3000:])
    assert sum(ln.startswith("ok ") for ln in proc.stdout.splitlines()) == len(valid)
