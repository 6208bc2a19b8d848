"""Clearance benchmark: one goal check of the gripper and its load, vs Coal in the same run.

The problem is a stacking place on the shipped Panda cell: a Franka Hand
holding a wafer tray at the place pose, against the table and the cell's
five scene instances (3 moving parts x 6 obstacles). Measured, interleaved
in blocks so both share the machine's load:

- ``query``: :meth:`pbd.cell.clearance.Query.clearance`, one TCP pose;
- ``swept``: :meth:`Query.swept` over the 80 mm pre-place -> place segment
  (41 poses at the 2 mm step);
- ``coal``: the same 24 box pairs through Coal's GJK/EPA signed distance
  (the FCL successor Pinocchio ships), boxes and transforms prebuilt: the
  peer for one ``query``.

    python benchmarks/clearance.py --json [--repeats 3000]

prints one JSON object and writes it to benchmarks/results/clearance.json.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pbd import geometry  # noqa: E402
from pbd.cell.clearance import Held, Obstacle, Query, object_box  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "clearance.json"
BLOCK = 100
FLIP = geometry.axis_angle((1, 0, 0), math.pi)


def _yawed(x: float, y: float, yaw: float) -> np.ndarray:
    return geometry.transform(geometry.axis_angle((0, 0, 1), yaw), (x, y, 0.0))


def problem() -> tuple[Query, list[Obstacle], np.ndarray, np.ndarray]:
    """A tray placed on the stack plate of the shipped cell: query, obstacles, pre-place, place."""
    obstacles = [
        Obstacle.table(1.2, 1.0, 0.45, 0.0),
        Obstacle.object("wafer_tray#2", (0.12, 0.06, 0.025), _yawed(0.36, -0.16, -0.4)),
        Obstacle.object("wafer_tray#3", (0.12, 0.06, 0.025), _yawed(0.6, 0.1, 1.2)),
        Obstacle.object("stack_plate#20", (0.22, 0.1, 0.01), _yawed(0.4, 0.18, 0.0)),
        Obstacle.object("inspection_fixture#30", (0.2, 0.12, 0.03), _yawed(0.62, -0.24, -0.3)),
        Obstacle.object("wafer_tray#4", (0.12, 0.06, 0.025), _yawed(0.25, 0.0, 0.3)),
    ]
    grasp = geometry.transform(FLIP, (0.0, 0.0, 0.0125))
    held = Held("wafer_tray#1", (0.12, 0.06, 0.025), geometry.invert(grasp))
    query = Query(obstacles, held=held, support="stack_plate#20", ignore={"wafer_tray#1"})
    target = _yawed(0.4, 0.18, 0.0) @ geometry.transform(None, (0.0, 0.0, 0.01))
    pre = target @ geometry.transform(None, (0, 0, 0.08)) @ grasp
    return query, obstacles, pre, target @ grasp


def coal_peer(query: Query, obstacles: list[Obstacle], world_T_tcp: np.ndarray, width: float):
    """A closure giving the same pairs' smallest signed distance by Coal, or None without it."""
    try:
        import coal
    except ImportError:
        return None
    parts = [b.transformed(world_T_tcp) for b in query.gripper.boxes(width)]
    held = query.held
    parts.append(object_box(held.size, world_T_tcp @ held.tcp_T_object))
    kept = [o.box for o in obstacles if o.name in query.obstacle_names]

    def shape(box):
        return coal.Box(*box.size), coal.Transform3s(box.pose[:3, :3], box.pose[:3, 3])

    a, b = [shape(p) for p in parts], [shape(o) for o in kept]
    request = coal.DistanceRequest()

    def run() -> float:
        return min(coal.distance(*x, *y, request, coal.DistanceResult()) for x in a for y in b)

    return run


def stats(samples: list[float]) -> dict:
    us = np.array(samples) * 1e6
    return {
        "median_us": round(float(np.median(us)), 1),
        "p99_us": round(float(np.percentile(us, 99)), 1),
        "max_us": round(float(us.max()), 1),
        "n": len(samples),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--json", action="store_true", help="print JSON (the only output)")
    parser.add_argument("--repeats", type=int, default=3000)
    args = parser.parse_args()
    query, obstacles, pre, at = problem()
    width = 0.06
    peer = coal_peer(query, obstacles, at, width)
    timed = {"query": [], "swept": [], "coal": []}
    calls = {
        "query": lambda: query.clearance(at, width),
        "swept": lambda: query.swept(pre, at, width),
        "coal": peer,
    }
    for _ in range(max(1, args.repeats // BLOCK)):
        for name, call in calls.items():
            if call is None:
                continue
            n = BLOCK if name != "swept" else BLOCK // 10
            for _ in range(n):
                t0 = time.perf_counter()
                call()
                timed[name].append(time.perf_counter() - t0)
    ours = query.clearance(at, width)
    result = {
        "problem": "Franka Hand + held tray at a place pose vs table + 5 objects (24 box pairs)",
        "query": stats(timed["query"]),
        "swept_41_poses": stats(timed["swept"]),
        "coal_same_pairs": stats(timed["coal"]) if timed["coal"] else None,
        "binding": ours.describe(),
        "smallest_gap_m": {
            "pbd_lower_bound": float(query.gaps(at, width).min()),
            "coal_exact": peer() if peer else None,
        },
        "tick_budget_us": 20000,
    }
    if result["coal_same_pairs"]:
        result["coal_over_query"] = round(
            result["coal_same_pairs"]["median_us"] / result["query"]["median_us"], 2
        )
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
