"""Clearance benchmark: one goal check of the gripper and its load, vs Coal in the same run.

The problem is a stacking place on the shipped Panda cell: a Franka Hand
holding a wafer tray at the place pose, against the table and the cell's
five scene instances (3 moving parts x 6 obstacles). Measured, interleaved
in blocks so both share the machine's load:

- ``query``: :meth:`pbd.cell.clearance.Query.clearance`, one TCP pose;
- ``swept``: :meth:`Query.swept` over the 80 mm pre-place -> place segment
  (41 poses at the 2 mm step);
- ``coal`` / ``coal_swept``: the same box pairs through Coal's GJK/EPA
  signed distance (the FCL successor Pinocchio ships), the obstacles' shapes
  prebuilt, the moving parts' transforms made per pose: the peers of
  ``query`` and ``swept``.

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
from pbd.cell.clearance import (  # noqa: E402
    Held,
    Obstacle,
    Query,
    interpolate,
    object_box,
    sweep_fractions,
)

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


def coal_peer(query: Query, obstacles: list[Obstacle], width: float):
    """Coal on the same pairs: smallest signed distance over some TCP poses, or None."""
    try:
        import coal
    except ImportError:
        return None
    local = list(query.gripper.boxes(width))
    local.append(object_box(query.held.size, query.held.tcp_T_object))
    part_shapes = [coal.Box(*box.size) for box in local]
    kept = [o.box for o in obstacles if o.name in query.obstacle_names]
    fixed = [(coal.Box(*o.size), coal.Transform3s(o.pose[:3, :3], o.pose[:3, 3])) for o in kept]
    request = coal.DistanceRequest()

    def run(poses: list[np.ndarray]) -> float:
        best = np.inf
        for world_T_tcp in poses:
            for shape, box in zip(part_shapes, local, strict=True):
                pose = world_T_tcp @ box.pose
                moved = coal.Transform3s(pose[:3, :3], pose[:3, 3])
                for other, where in fixed:
                    best = min(
                        best,
                        coal.distance(shape, moved, other, where, request, coal.DistanceResult()),
                    )
        return best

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
    peer = coal_peer(query, obstacles, width)
    sweep = list(interpolate(pre, at, sweep_fractions(pre, at, query.reach(width))))
    timed = {"query": [], "swept": [], "coal": [], "coal_swept": []}
    calls = {
        "query": lambda: query.clearance(at, width),
        "swept": lambda: query.swept(pre, at, width),
        "coal": (lambda: peer([at])) if peer else None,
        "coal_swept": (lambda: peer(sweep)) if peer else None,
    }
    for _ in range(max(1, args.repeats // BLOCK)):
        for name, call in calls.items():
            if call is None:
                continue
            n = BLOCK // 10 if "swept" in name else BLOCK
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
        "coal_swept_41_poses": stats(timed["coal_swept"]) if timed["coal_swept"] else None,
        "binding": ours.describe(),
        "smallest_gap_m": {
            "pbd_lower_bound": float(query.gaps(at, width).min()),
            "coal_exact": peer([at]) if peer else None,
        },
        "tick_budget_us": 20000,
    }
    if peer:
        for ours_key, theirs in (
            ("query", "coal_same_pairs"),
            ("swept_41_poses", "coal_swept_41_poses"),
        ):
            ratio = result[theirs]["median_us"] / result[ours_key]["median_us"]
            result[f"{theirs}_over_{ours_key}"] = round(ratio, 2)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
