"""Smoke test of ``benchmarks/cycle_time.py``: the machine-tending example (the shortest)
through the script's own functions, the JSON's shape, stop points found and a bound
that is positive and below the simulated time; the 1-D profiles against closed forms."""

import json
import math
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
from bench_script import load_benchmark

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "benchmarks" / "cycle_time.py"


@pytest.fixture(scope="module")
def bench() -> ModuleType:
    return load_benchmark("cycle_time")


def test_machine_tending_against_its_bound(bench: ModuleType, tmp_path: Path) -> None:
    result = bench.run(["machine_tending"], franka=False)
    out = tmp_path / "cycle_time.json"
    out.write_text(json.dumps(result), encoding="utf-8")  # plain JSON all through
    assert json.loads(out.read_text()) == result
    for key in ("examples", "franka", "bars", "bars_met", "meets_bars", "machine"):
        assert key in result
    assert isinstance(result["meets_bars"], bool)
    assert result["franka"] == {"ran": False, "why": "not asked (--franka)"}
    r = result["examples"]["machine_tending"]
    for key in (
        "sim_time_s",
        "motion_s",
        "placement_error_mm",
        "placement_true_error_mm",
        "stops",
        "segments",
        "bound_s",
        "ratio_to_bound",
        "ur_movel_s",
        "ratio_to_ur_movel",
        "camera_captures",
    ):
        assert key in r
    assert r["status"] == "success"
    assert r["stops"] >= 3 and r["segments"] == r["stops"] - 1
    assert 0.0 < r["bound_s"]["total"] < r["sim_time_s"]
    assert r["bound_s"]["motion"] > 0.0 and r["bound_s"]["task_waits"] == 2.0
    assert r["camera_captures"] > 0
    assert r["ratio_to_bound"] > 1.0
    assert r["ur_movel_s"]["total"] > r["bound_s"]["total"]  # slower limits, same stops
    assert set(result["bars_met"]["machine_tending"]) == {
        "success",
        "ratio_to_bound_le_1.25",
        "placement_error_le_0.2mm",
    }


def test_profiles_match_closed_forms(bench: ModuleType) -> None:
    # long enough to cruise: d / v + v / a + a / j (the jerk phases add a / j)
    assert bench.optimal_time(1.0, 0.5, 2.0, 20.0) == pytest.approx(2.0 + 0.25 + 0.1, abs=1e-6)
    assert bench.trapezoid_time(1.0, 0.25, 1.2) == pytest.approx(4.0 + 0.25 / 1.2)
    assert bench.trapezoid_time(0.01, 0.25, 1.2) == pytest.approx(2 * math.sqrt(0.01 / 1.2))
    assert bench.optimal_time(0.0, 0.5, 2.0, 20.0) == 0.0


def test_stops_of_a_synthetic_trace(bench: ModuleType) -> None:
    # at rest 0.1 s, 0.1 m along x in 0.5 s, at rest 0.1 s (2 ms samples)
    times = np.arange(0.0, 0.7 + 1e-9, 0.002)
    x = np.clip((times - 0.1) / 0.5, 0.0, 1.0)
    x = 0.1 * (3 * x**2 - 2 * x**3)
    poses = np.repeat(np.eye(4)[None], len(times), axis=0)
    poses[:, 0, 3] = x
    stops, merged = bench.find_stops(times, poses)
    assert merged == 0 and len(stops) == 2
    assert stops[0].left == pytest.approx(0.1, abs=0.02)
    assert stops[1].arrival[0, 3] == pytest.approx(0.1, abs=1e-4)


def test_a_stop_between_two_motions_counts_however_brief(bench: ModuleType) -> None:
    # 20 mm along x, then 20 mm along y, each at a constant acceleration then deceleration
    # (0.32 m/s²): under 1 mm/s for 8 ms only between them, as a tracked arm stops
    # between two trajectories, shorter than a jerk-limited taper would be
    times = np.arange(0.0, 1.0 + 1e-9, 0.002)

    def bang_bang(u: np.ndarray) -> np.ndarray:
        return 0.02 * np.where(u < 0.5, 2 * u**2, 1 - 2 * (1 - u) ** 2)

    poses = np.repeat(np.eye(4)[None], len(times), axis=0)
    poses[:, 0, 3] = bang_bang(np.clip(times / 0.5, 0.0, 1.0))
    poses[:, 1, 3] = bang_bang(np.clip((times - 0.5) / 0.5, 0.0, 1.0))
    stops, _ = bench.find_stops(times, poses)
    assert len(stops) == 3
    assert stops[1].arrival[0, 3] == pytest.approx(0.02, abs=1e-5)
    assert stops[1].arrival[1, 3] == pytest.approx(0.0, abs=1e-5)
    assert stops[1].left - stops[1].arrived < 0.010  # a jerk-limited stop at 50 m/s³: 12.6 ms
