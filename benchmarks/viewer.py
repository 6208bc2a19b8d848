"""Viewer benchmark: what ``ViewerServer.update()`` costs the engine loop, against a tick.

The stacking example runs on the sim_panda cell with a viewer attached (no
browser connected; viser serialises for clients on its own thread). After
every engine tick the loop calls ``update()``, far more often than the ~30 Hz
of wall time a live run needs, so every call sees a moving robot:

- ``update_moving``: ``update()`` after each tick (robot, TCP, camera, held
  object, frames and ghosts change);
- ``update_static``: ``update()`` again at once with nothing changed (the
  pose cache's cost);
- the peer: ``engine.tick()`` of the same ticks, timed in the same loop.

    python benchmarks/viewer.py --json [--ticks 1500]

prints one JSON object and writes it to benchmarks/results/viewer.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pbd.bt.engine import Engine  # noqa: E402
from pbd.cli.view import cell_urdf  # noqa: E402
from pbd.view.frame_editor import object_defs  # noqa: E402
from pbd.view.server import ViewerServer  # noqa: E402

CELL = ROOT / "examples" / "cells" / "sim_panda.json"
TASK = ROOT / "examples" / "wafer_tray_stacking.json"
FRAME_BUDGET_US = 1e6 / 30.0


def stats(samples_s: list[float]) -> dict:
    us = np.asarray(samples_s) * 1e6
    return {
        "median_us": round(float(np.median(us)), 1),
        "p99_us": round(float(np.percentile(us, 99)), 1),
        "max_us": round(float(np.max(us)), 1),
        "n": int(us.size),
    }


def run(ticks: int) -> dict:
    engine = Engine.load(TASK, CELL)
    viewer = ViewerServer(engine.cell, port=0, objects=object_defs(CELL),
                          urdf=cell_urdf(engine.cell_file, CELL.parent))  # fmt: skip
    viewer.start()
    viewer.attach_engine(engine)
    tick_s, moving_s, static_s = [], [], []
    try:
        for _ in range(ticks):
            if engine.finished:
                break
            t0 = time.perf_counter()
            engine.tick()
            t1 = time.perf_counter()
            viewer.update()
            t2 = time.perf_counter()
            viewer.update()
            t3 = time.perf_counter()
            tick_s.append(t1 - t0)
            moving_s.append(t2 - t1)
            static_s.append(t3 - t2)
        nodes = len(viewer.node_names())
    finally:
        viewer.stop()
    moving, static, tick = stats(moving_s), stats(static_s), stats(tick_s)
    return {
        "benchmark": "viewer",
        "task": TASK.name,
        "cell": CELL.name,
        "sim_time_s": round(engine.cell.clock.now(), 3),
        "scene_nodes": nodes,
        "update_moving": moving,
        "update_static": static,
        "peer_engine_tick": tick,
        "ratio_update_to_tick_median": round(moving["median_us"] / tick["median_us"], 3),
        "update_share_of_30hz_frame_median": round(moving["median_us"] / FRAME_BUDGET_US, 4),
        "python": platform.python_version(),
        "cpus": os.cpu_count(),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--ticks", type=int, default=1500, help="engine ticks to run")
    args = parser.parse_args()
    result = run(args.ticks)
    out = ROOT / "benchmarks" / "results" / "viewer.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
