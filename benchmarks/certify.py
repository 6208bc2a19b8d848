"""Certification benchmark: how robust every example is, and trials per minute on each backend.

``robustness``: every example task at ``shop-floor`` (``--robust-trials``, default 200)
and at ``harsh`` (``--harsh-trials``, default 100): success rate with its Wilson 95 %
interval, the failure clusters (step, reason, seeds) and the placement errors, seen and
true. Bars: the wafer task's lower bound >= 97 % and observed >= 99 % at ``shop-floor``,
every example >= 95 % observed there.

``scaling``, all in one run, on the same seeds of the ``shop-floor`` preset:

- ``pool_1``: the process pool with one worker (the single-core reference);
- ``pool_all``: the process pool with one worker per core;
- ``ray_local``: a local Ray instance with one CPU per core (started before the clock
  runs: starting Ray is a fixed cost, not a per-trial one);
- ``ray_task_overhead``: what Ray adds per task, from no-op tasks round-tripped on the
  same instance.

Derived: scaling efficiency = pool_all / (cores x pool_1); Ray over the pool; and a
projection of 10 000 trials on a 64-core cluster from the measured per-trial cost
(median trial wall time on the pool) and Ray's per-task overhead.

    python benchmarks/certify.py --json [--trials 12] [--sections robustness,scaling]

prints one JSON object and writes it to benchmarks/results/certify.json.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from pbd.certify.ray_backend import start_ray  # noqa: E402
from pbd.certify.run import certify, default_workers  # noqa: E402
from pbd.dsl.perturbation import PRESETS  # noqa: E402

TASK = ROOT / "examples" / "wafer_tray_stacking.json"
CELL = ROOT / "examples" / "cells" / "sim_panda.json"
EXAMPLES = {
    "wafer_tray_stacking": ("wafer_tray_stacking.json", "sim_panda.json"),
    "machine_tending": ("machine_tending.json", "sim_panda.json"),
    "sort_parts": ("sort_parts.json", "sim_sorting.json"),
}
PROJECTED_TRIALS, PROJECTED_CORES = 10_000, 64


def measure(label: str, trials: int, **backend) -> dict:
    report = certify(TASK, CELL, PRESETS["shop-floor"], trials=trials, **backend)
    x = report.execution
    print(f"{label}: {x.trials_per_minute:.2f} trials/min", file=sys.stderr)
    return {
        "workers": x.workers,
        "trials": trials,
        "successes": report.successes,
        "wall_time_s": round(x.wall_time_s, 3),
        "trials_per_minute": round(x.trials_per_minute, 3),
        "median_trial_wall_s": round(x.median_trial_wall_s or 0.0, 3),
        "entries": [e.model_dump(mode="json") for e in report.entries],
    }


def robustness_of(task: Path, cell: Path, preset: str, trials: int) -> dict:
    """One example at one preset: its rate, interval, failure clusters and errors."""
    t = time.perf_counter()
    report = certify(task, cell, PRESETS[preset], trials=trials)
    low, high = report.confidence_95 or (None, None)
    print(
        f"{task.stem} at {preset}: {report.successes}/{report.trials} "
        f"({time.perf_counter() - t:.0f} s)",
        file=sys.stderr,
    )
    return {
        "trials": report.trials,
        "successes": report.successes,
        "errors": report.errors,
        "success_rate": report.success_rate,
        "confidence_95": [round(low, 4), round(high, 4)] if low is not None else None,
        "failures": [
            {
                "pointer": g.pointer,
                "step": g.step,
                "reason": g.reason,
                "count": g.count,
                "seeds": g.seeds[:8],
            }
            for g in report.failures
        ],
        "placement_error_m": report.placement_error_m.model_dump(),
        "true_placement_error_m": report.true_placement_error_m.model_dump(),
        "cycle_time_s": report.cycle_time_s.model_dump(),
    }


def robustness(shop_floor_trials: int, harsh_trials: int) -> dict:
    """Every example at shop-floor and at harsh, and the bars."""
    runs = {
        name: {
            preset: robustness_of(
                ROOT / "examples" / task, ROOT / "examples" / "cells" / cell, preset, trials
            )
            for preset, trials in (("shop-floor", shop_floor_trials), ("harsh", harsh_trials))
            if trials > 0
        }
        for name, (task, cell) in EXAMPLES.items()
    }
    shop = {name: r["shop-floor"] for name, r in runs.items() if "shop-floor" in r}
    wafer = shop.get("wafer_tray_stacking")
    return {
        "examples": runs,
        "bars": {
            "wafer_lower_95_ge_0_97": bool(wafer and wafer["confidence_95"][0] >= 0.97),
            "wafer_observed_ge_0_99": bool(wafer and wafer["success_rate"] >= 0.99),
            "every_example_observed_ge_0_95": all(r["success_rate"] >= 0.95 for r in shop.values()),
        },
    }


def ray_task_overhead(tasks: int = 200) -> dict:
    """Median wall time of a no-op Ray task round trip, one at a time, and the
    throughput of many in flight (what the scheduler adds to each trial)."""
    import ray

    @ray.remote(num_cpus=1)
    def noop(i: int) -> int:
        return i

    ray.get([noop.remote(i) for i in range(20)])  # workers up
    rtts = []
    for i in range(50):
        t = time.perf_counter()
        ray.get(noop.remote(i))
        rtts.append(time.perf_counter() - t)
    t = time.perf_counter()
    ray.get([noop.remote(i) for i in range(tasks)])
    batch = time.perf_counter() - t
    rtts.sort()
    return {
        "round_trip_median_ms": round(1000 * rtts[len(rtts) // 2], 3),
        "round_trip_max_ms": round(1000 * rtts[-1], 3),
        "batch_per_task_ms": round(1000 * batch / tasks, 3),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print the JSON result")
    parser.add_argument("--trials", type=int, default=12, help="trials per scaling configuration")
    parser.add_argument("--robust-trials", type=int, default=200, help="per example, shop-floor")
    parser.add_argument("--harsh-trials", type=int, default=100, help="per example, harsh")
    parser.add_argument(
        "--sections", default="robustness,scaling", help="comma-separated: robustness, scaling"
    )
    args = parser.parse_args()
    sections = set(args.sections.split(","))
    unknown = sections - {"robustness", "scaling"}
    if unknown:
        parser.error(f"unknown section(s): {', '.join(sorted(unknown))}")
    load_before = os.getloadavg()[0]
    result: dict = {"benchmark": "certify"}
    if "robustness" in sections:
        result["robustness"] = robustness(args.robust_trials, args.harsh_trials)
    if "scaling" in sections:
        result["scaling"] = scaling(args.trials)
    result["machine"] = {
        "cpus": os.cpu_count(),
        "python": sys.version.split()[0],
        "load_average_1min_before": round(load_before, 2),
        "load_average_1min_after": round(os.getloadavg()[0], 2),
    }
    out = ROOT / "benchmarks" / "results" / "certify.json"
    if out.is_file():  # the sections not run this time stay as the last run left them
        last = json.loads(out.read_text(encoding="utf-8"))
        result = {**{k: last[k] for k in ("robustness", "scaling") if k in last}, **result}
    out.write_text(json.dumps(result) + "\n", encoding="utf-8")
    if args.json:
        print(json.dumps(result, indent=2))


def scaling(trials: int) -> dict:
    """The pool with one worker, with every core, and Ray, on the same seeds."""
    cores = default_workers()
    pool_1 = measure("pool, 1 worker", trials, workers=1)
    pool_all = measure(f"pool, {cores} workers", trials, workers=cores)
    t = time.perf_counter()
    start_ray("local", num_cpus=cores)
    ray_start_s = time.perf_counter() - t
    try:
        ray_local = measure("ray local", trials, ray_address="local")
        overhead = ray_task_overhead()
    finally:
        import ray

        ray.shutdown()
    same = pool_all["entries"] == ray_local["entries"] == pool_1["entries"]
    efficiency = pool_all["trials_per_minute"] / (cores * pool_1["trials_per_minute"])
    per_trial_s = pool_all["median_trial_wall_s"]
    per_task_s = overhead["round_trip_median_ms"] / 1000
    waves = math.ceil(PROJECTED_TRIALS / PROJECTED_CORES)
    projected_s = waves * (per_trial_s + per_task_s)
    return {
        "task": str(TASK.relative_to(ROOT)),
        "preset": "shop-floor",
        "cores": cores,
        "pool_1": {k: v for k, v in pool_1.items() if k != "entries"},
        "pool_all": {k: v for k, v in pool_all.items() if k != "entries"},
        "ray_local": {k: v for k, v in ray_local.items() if k != "entries"},
        "ray_start_s": round(ray_start_s, 2),
        "ray_task_overhead": overhead,
        "same_entries_on_every_backend": same,
        "scaling_efficiency": round(efficiency, 3),
        "ray_over_pool": round(ray_local["trials_per_minute"] / pool_all["trials_per_minute"], 3),
        "projection": {
            "trials": PROJECTED_TRIALS,
            "cores": PROJECTED_CORES,
            "per_trial_s": per_trial_s,
            "ray_per_task_s": per_task_s,
            "formula": "ceil(trials / cores) * (per_trial_s + ray_per_task_s)",
            "wall_time_min": round(projected_s / 60, 1),
            "ray_overhead_share": round(per_task_s / (per_trial_s + per_task_s), 5),
        },
        "bars": {
            "scaling_efficiency_ge_0_8": efficiency >= 0.8,
            "ray_within_20pct_of_pool": ray_local["trials_per_minute"]
            >= 0.8 * pool_all["trials_per_minute"],
        },
    }


if __name__ == "__main__":
    main()
