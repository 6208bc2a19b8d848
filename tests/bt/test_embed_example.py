"""``examples/embed.py``, the example ``docs/embedding.md`` walks through, runs and succeeds."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from .helpers import REPO


def _embed(*args: str | Path) -> subprocess.CompletedProcess:
    path = str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")
    # one BLAS thread: the control layer's matrices are tiny, extra threads only contend
    env = dict(os.environ, PYTHONPATH=path, OPENBLAS_NUM_THREADS="1")
    return subprocess.run(
        [sys.executable, str(REPO / "examples" / "embed.py"), *map(str, args)],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )


def test_embed_example_runs_the_sorting_task(tmp_path: Path) -> None:
    report_path = tmp_path / "report.json"
    proc = _embed("--report", report_path)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stdout.splitlines()
    # it answered the Confirm step, paused on the first Grasp and resumed it
    assert any("operator asked 'Parts loaded on the table and bins empty?'" in x for x in lines)
    kinds = [line.split()[1] for line in lines if line.strip().endswith(("paused", "resumed"))]
    assert kinds == ["paused", "resumed"]
    report = json.loads(report_path.read_text())
    assert report["success"] is True
    assert report["cell"] == "sim_sorting"
    assert len(report["placements"]) == 3
    grasps = [s for s in report["steps"] if s["primitive"] == "Grasp"]
    assert grasps[0]["duration_s"] > 1.0  # the pause is inside the first Grasp, done once
    assert len({s["label"] for s in grasps}) == len(grasps)


def test_embed_example_reports_invalid_files(tmp_path: Path) -> None:
    task = tmp_path / "task.json"
    task.write_text('{"schema_version": 1, "kind": "task", "steps": []}')
    proc = _embed(task)
    assert proc.returncode == 1
    assert "Traceback" not in proc.stderr
    errors = proc.stderr.splitlines()
    assert f"{task}:1:1: error[missing-field]: missing required field 'name' (at /name)" in errors
    assert any(line.startswith(f"{task}:1:") and line.endswith("(at /steps)") for line in errors)
