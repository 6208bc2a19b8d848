"""Engine benchmark: how fast the sim runs the paper's task, what a tree tick costs, compile time.

- ``stacking``: the wafer-tray stacking example on the sim_panda cell, run to the end
  (median of ``--runs``): simulated time over wall time, with the wall time split
  into behaviour-tree ticks, cell advances (control steps) and tactile reads measured
  in the same runs, so each share is a ratio and not a raw time. The peer: the same
  runs with BLAS limited to one thread (``threadpoolctl``). The compiled perception
  and control kernels are loaded first, as ``pbd run`` does before it starts (the
  time is reported as ``kernel_warm_up_s``); bar: ≥ 20x real time.
- ``tick_overhead``: what one node costs per tick, on the stacking tree (tree tick
  time divided by the nodes on the running path, cell advance excluded) and on
  wide trees of N idle nodes ticked every tick: bare py_trees leaves (the peer)
  and the engine's own Wait primitive (its lifecycle and timeout bookkeeping).
- ``compile_1000``: a generated 1,000-primitive task written to a temp dir; time of
  ``load_task`` (parse, validate, resolve) and of ``Compiler.compile``, separately.

    python benchmarks/engine.py --json [--runs 3]

prints one JSON object and writes it to benchmarks/results/engine.json.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import py_trees
from py_trees.common import Status
from threadpoolctl import threadpool_info, threadpool_limits

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pbd.bt.compiler import Compiler  # noqa: E402
from pbd.bt.engine import Engine  # noqa: E402
from pbd.bt.primitives.wait import WaitBehaviour  # noqa: E402
from pbd.control.warmup import warm_up as warm_control  # noqa: E402
from pbd.dsl import steps as s  # noqa: E402
from pbd.dsl.validate import load_task  # noqa: E402
from pbd.perception.warmup import warm_up as warm_perception  # noqa: E402

EXAMPLES = ROOT / "examples"
TASK = EXAMPLES / "wafer_tray_stacking.json"
CELL = EXAMPLES / "cells" / "sim_panda.json"


def _us(values_s) -> dict:
    v = np.asarray(values_s, dtype=np.float64) * 1e6
    return {
        "median_us": float(np.median(v)),
        "p99_us": float(np.percentile(v, 99)),
        "max_us": float(v.max()),
        "n": int(v.size),
    }


def _timed(fn: Callable[[], object], sink: list[float]) -> Callable[[], object]:
    def wrapper() -> object:
        t0 = time.perf_counter()
        out = fn()
        sink.append(time.perf_counter() - t0)
        return out

    return wrapper


def stacking_run() -> dict:
    """One full run, its tree ticks, cell advances and tactile readings timed apart.

    A run that fails is returned as ``{"failure": message}`` and counted, not timed.

    The wall time is the sum of ``Engine.tick`` calls (what a run costs); the
    counting of running nodes between ticks is left out of it. Tactile time is
    the part of the cell advance spent reading (and waiting for) the sensor's
    stream from its simulator over the pty.
    """
    with Engine.load(TASK, CELL) as engine:
        tree_s: list[float] = []
        advance_s: list[float] = []
        tactile_s: list[float] = []
        path_nodes: list[int] = []
        engine.tree.tick = _timed(engine.tree.tick, tree_s)  # type: ignore[method-assign]
        advance = engine.cell.clock.wait
        tactile = engine.cell.tactile
        pressure = tactile.pressure_at

        def timed_advance(dt: float) -> None:
            t0 = time.perf_counter()
            advance(dt)
            advance_s.append(time.perf_counter() - t0)

        def timed_pressure(now: float) -> float:
            t0 = time.perf_counter()
            out = pressure(now)
            tactile_s.append(time.perf_counter() - t0)
            return out

        engine.cell.clock.wait = timed_advance  # type: ignore[method-assign]
        tactile.pressure_at = timed_pressure  # type: ignore[method-assign]
        wall = 0.0
        while not engine.finished:
            t0 = time.perf_counter()
            engine.tick()
            wall += time.perf_counter() - t0
            path_nodes.append(sum(n.status is Status.RUNNING for n in engine.root.iterate()))
        report = engine.report()
    if not report.success:
        return {"failure": report.failure}
    return {
        "sim_s": engine.cell.clock.now(),
        "wall_s": wall,
        "tree_s": tree_s,
        "advance_s": advance_s,
        "tactile_s": tactile_s,
        "path_nodes": path_nodes,
        "worst_placement_mm": max(p["error_m"] for p in report.placements) * 1e3,
        "worst_true_placement_mm": max(p["true_error_m"] for p in report.placements) * 1e3,
        "node_count": sum(1 for _ in engine.root.iterate()),
    }


def bench_stacking(runs: int) -> tuple[dict, dict]:
    attempts = [stacking_run() for _ in range(runs)]
    failures = [r["failure"] for r in attempts if "failure" in r]
    results = [r for r in attempts if "failure" not in r]
    if not results:
        raise RuntimeError(f"every stacking run failed: {failures}")
    ratios = [r["sim_s"] / r["wall_s"] for r in results]
    best = results[int(np.argsort(ratios)[len(ratios) // 2])]  # the median run
    tree = np.asarray(best["tree_s"])
    per_node = tree / np.maximum(np.asarray(best["path_nodes"]), 1)
    stacking = {
        "runs": runs,
        "failed_runs": failures,
        "sim_time_s": round(best["sim_s"], 4),
        "wall_time_s": [round(r["wall_s"], 4) for r in results],
        "sim_over_wall_median": statistics.median(ratios),
        "sim_over_wall_all": [round(x, 2) for x in ratios],
        "tree_share_of_wall": float(tree.sum() / best["wall_s"]),
        "cell_advance_share_of_wall": float(np.sum(best["advance_s"]) / best["wall_s"]),
        "tactile_read_share_of_wall": float(np.sum(best["tactile_s"]) / best["wall_s"]),
        "tactile_reads": len(best["tactile_s"]),
        "ticks": int(tree.size),
        "worst_placement_mm": best["worst_placement_mm"],
    }
    tick = {
        "stacking_tree": {
            "nodes": best["node_count"],
            "running_path_nodes_median": float(np.median(best["path_nodes"])),
            "tree_tick": _us(tree),
            "per_running_node": _us(per_node),
            "peer_cell_advance_per_tick": _us(best["advance_s"]),
        }
    }
    return stacking, tick


def _tick_wide(root: py_trees.behaviour.Behaviour, ticks: int) -> list[float]:
    tree = py_trees.trees.BehaviourTree(root)
    times = []
    for _ in range(ticks):
        t0 = time.perf_counter()
        tree.tick()
        times.append(time.perf_counter() - t0)
    return times


def bench_wide(n: int, ticks: int) -> dict:
    """N idle nodes under a parallel, every one ticked every tick."""
    policy = py_trees.common.ParallelPolicy.SuccessOnAll(synchronise=False)
    bare = py_trees.composites.Parallel(
        "bare",
        policy,
        children=[py_trees.behaviours.Running(f"idle {i}") for i in range(n)],
    )
    with Engine.load(TASK, CELL) as engine:
        wait = s.Wait.model_validate({"type": "Wait", "duration": 1e9})
        primitives = py_trees.composites.Parallel(
            "waits",
            policy,
            children=[
                WaitBehaviour(engine.ctx, wait, f"/steps/{i}", 0, f"Wait {i}") for i in range(n)
            ],
        )
        bare_s = np.asarray(_tick_wide(bare, ticks)) / n
        prim_s = np.asarray(_tick_wide(primitives, ticks)) / n
    return {
        "nodes": n,
        "ticks": ticks,
        "peer_py_trees_running_leaf_per_node": _us(bare_s),
        "wait_primitive_per_node": _us(prim_s),
        "primitive_over_peer_median": float(np.median(prim_s) / np.median(bare_s)),
    }


def generated_task(n_primitives: int) -> dict:
    """A task of ``n_primitives`` primitives: survey, then grasp-and-place cycles in retries."""
    cycle = [
        {"type": "Move", "configuration": "home"},
        {"type": "Move", "to": "survey"},
        {"type": "Perceive", "objects": ["wafer_tray#1", "stack_plate"]},
        {
            "type": "Retry",
            "count": 2,
            "steps": [
                {"type": "Grasp", "object": "wafer_tray#1"},
                {"type": "Place", "object": "wafer_tray#1", "on": "stack_plate"},
            ],
        },
    ]
    per_cycle = 5
    if n_primitives % per_cycle:
        raise ValueError(f"n_primitives must be a multiple of {per_cycle}")
    stacking = json.loads(TASK.read_text())
    return {
        "schema_version": 1,
        "kind": "task",
        "name": f"generated_{n_primitives}",
        "objects": [{"include": "objects/trays.json"}],
        "poses": stacking["poses"],
        "steps": cycle * (n_primitives // per_cycle),
    }


def bench_compile(n_primitives: int, repeats: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        shutil.copytree(EXAMPLES / "objects", root / "objects")
        path = root / "generated.json"
        path.write_text(json.dumps(generated_task(n_primitives), indent=2))
        load_s, compile_s = [], []
        for _ in range(repeats):
            t0 = time.perf_counter()
            resolved, _ = load_task(path)
            t1 = time.perf_counter()
            compiler = Compiler(None)
            root_node = compiler.compile(resolved)
            t2 = time.perf_counter()
            load_s.append(t1 - t0)
            compile_s.append(t2 - t1)
        if len(compiler.primitives) != n_primitives:
            raise RuntimeError(f"compiled {len(compiler.primitives)} primitives")
        return {
            "primitives": n_primitives,
            "nodes": sum(1 for _ in root_node.iterate()),
            "file_bytes": path.stat().st_size,
            "repeats": repeats,
            "load_task_s_median": statistics.median(load_s),
            "compile_s_median": statistics.median(compile_s),
            "compile_per_primitive_us": statistics.median(compile_s) / n_primitives * 1e6,
        }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--runs", type=int, default=3, help="stacking runs (median taken)")
    parser.add_argument("--wide", type=int, default=200, help="nodes of the wide trees")
    parser.add_argument("--ticks", type=int, default=500, help="ticks of the wide trees")
    args = parser.parse_args()
    blas = [i for i in threadpool_info() if i.get("user_api") == "blas"]
    warm_up_s = warm_perception() + warm_control()  # as `pbd run` does before it starts
    stacking, tick = bench_stacking(args.runs)
    # the peer: the same runs with one BLAS thread (the control layer's matrices are tiny;
    # on a shared machine extra BLAS threads mostly contend)
    with threadpool_limits(limits=1, user_api="blas"):
        stacking_1, _ = bench_stacking(args.runs)
    tick["wide_tree"] = bench_wide(args.wide, args.ticks)
    result = {
        "benchmark": "engine",
        "stacking": stacking,
        "stacking_one_blas_thread": stacking_1,
        "one_blas_thread_speedup": stacking_1["sim_over_wall_median"]
        / stacking["sim_over_wall_median"],
        "tick_overhead": tick,
        "compile_1000": bench_compile(1000, 3),
        "kernel_warm_up_s": warm_up_s,
        "bars": {
            "placement_le_1mm": max(
                stacking["worst_placement_mm"], stacking_1["worst_placement_mm"]
            )
            <= 1.0,
            "real_time_ge_20x": stacking["sim_over_wall_median"] >= 20.0,
        },
        "machine": {
            "cpus": os.cpu_count(),
            "python": sys.version.split()[0],
            "blas_threads": [i.get("num_threads") for i in blas],
            "load_average_1min": os.getloadavg()[0],
        },
    }
    out = ROOT / "benchmarks" / "results" / "engine.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1) + "\n")
    if args.json:
        print(json.dumps(result))
        return
    st, tr, wide, comp = stacking, tick["stacking_tree"], tick["wide_tree"], result["compile_1000"]
    one = stacking_1
    print(
        f"stacking: {st['sim_time_s']:.1f} s simulated, {st['sim_over_wall_median']:.1f}x real "
        f"time (median of {st['runs']}; {one['sim_over_wall_median']:.1f}x "
        f"with one BLAS thread); tree {st['tree_share_of_wall']:.1%}, tactile reads "
        f"{st['tactile_read_share_of_wall']:.1%} of wall\n"
        f"tick: {tr['tree_tick']['median_us']:.0f} us per stacking-tree tick, "
        f"{tr['per_running_node']['median_us']:.1f} us per running node; wide tree "
        f"{wide['wait_primitive_per_node']['median_us']:.2f} us per Wait primitive vs "
        f"{wide['peer_py_trees_running_leaf_per_node']['median_us']:.2f} us per bare leaf\n"
        f"compile 1000 primitives: load {comp['load_task_s_median'] * 1e3:.0f} ms, "
        f"compile {comp['compile_s_median'] * 1e3:.0f} ms"
    )


if __name__ == "__main__":
    main()
