"""Smoke test of ``benchmarks/planning.py``: a few problems per robot, the JSON's shape,
and no colliding state on any path pbd's planner returned (the independent re-check)."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "benchmarks" / "planning.py"


def test_planning_benchmark_runs_and_pbd_paths_are_clear(tmp_path: Path) -> None:
    out = tmp_path / "planning.json"
    argv = [sys.executable, str(SCRIPT), "--json", "--problems", "3", "--validate-runs", "0"]
    done = subprocess.run(
        [*argv, "--out", str(out)], capture_output=True, text=True, timeout=240, cwd=ROOT
    )
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert result == json.loads(out.read_text())
    for key in ("robots", "bars", "bars_met", "meets_bars", "machine", "validate_wafer_s"):
        assert key in result
    assert isinstance(result["meets_bars"], bool)
    assert set(result["robots"]) == {"panda", "ur5e"}
    for robot in result["robots"].values():
        for planner in ("pbd", "ompl"):
            figures = robot[planner]
            for key in ("solved_rate", "median_ms", "p95_ms", "max_ms", "colliding_states"):
                assert key in figures
            assert figures["problems"] == 3
        assert robot["pbd"]["colliding_states"] == 0
        assert robot["pbd"]["paths_with_colliding_states"] == 0
        if robot["pbd"]["solved"]:
            assert robot["pbd"]["checked_states"] > 0
