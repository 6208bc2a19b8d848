"""A certification from start to report: trials on a backend, progress, the report."""

from __future__ import annotations

import os
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from pbd.certify.pool import BackendRun, run_pool
from pbd.certify.report import build_report, spec_reference
from pbd.certify.trial import TrialJob, TrialResult, check_inputs
from pbd.dsl.certification import CertificationReport, Execution
from pbd.dsl.perturbation import PerturbationFile


@dataclass
class Progress:
    """Trials done, the running success rate and the time left, as results arrive."""

    total: int
    started: float
    done: int = 0
    successes: int = 0
    errors: int = 0

    def add(self, result: TrialResult) -> None:
        self.done += 1
        self.successes += result.entry.outcome == "success"
        self.errors += result.entry.outcome == "error"

    def eta_s(self, now: float) -> float | None:
        if self.done == 0:
            return None
        return (now - self.started) / self.done * (self.total - self.done)

    def line(self, now: float) -> str:
        ran = self.done - self.errors
        rate = f"{self.successes / ran:.1%}" if ran else "-"
        eta = self.eta_s(now)
        left = f"{eta:.0f} s left" if eta is not None else "estimating"
        errors = f", {self.errors} could not run" if self.errors else ""
        return f"{self.done}/{self.total} trials, success {rate}{errors}, {left}"


def default_workers() -> int:
    """One worker per core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def certify(
    task: Path,
    cell: Path,
    spec: PerturbationFile,
    *,
    trials: int,
    spec_ref: str | None = None,
    first_seed: int = 0,
    workers: int | None = None,
    ray_address: str | None = None,
    on_progress: Callable[[Progress], None] = lambda _p: None,
) -> CertificationReport:
    """Run ``trials`` seeds (``first_seed`` on) of ``task`` on ``cell`` perturbed by
    ``spec``, on a process pool (default) or on Ray (``ray_address``: ``"local"`` or
    ``ray://HOST:PORT``), and report. Invalid files raise InvalidFiles before any
    trial; :class:`~pbd.certify.ray_backend.RayUnavailable` when Ray is not there."""
    check_inputs(task, cell)
    data = spec.model_dump(mode="json", by_alias=True, exclude_none=True)
    seeds = range(first_seed, first_seed + trials)
    jobs = [TrialJob(str(task), str(cell), data, seed) for seed in seeds]
    progress = Progress(len(jobs), time.perf_counter())

    def arrived(result: TrialResult) -> None:
        progress.add(result)
        on_progress(progress)

    start = time.perf_counter()
    run: BackendRun
    if ray_address is None:
        run = run_pool(jobs, workers or default_workers(), arrived)
    else:
        from pbd.certify.ray_backend import run_ray, start_ray

        started = start_ray(ray_address, workers)
        try:
            run = run_ray(jobs, arrived)
        finally:
            if started:
                import ray

                ray.shutdown()
    wall = time.perf_counter() - start
    walls = [r.wall_time_s for r in run.results if r.entry.outcome != "error"]
    execution = Execution(
        backend="pool" if ray_address is None else "ray",
        workers=run.workers,
        wall_time_s=wall,
        trials_per_minute=60.0 * len(run.results) / wall if wall > 0 else 0.0,
        median_trial_wall_s=statistics.median(walls) if walls else None,
        worker_retries=run.retries,
    )
    ref = spec_ref or spec_reference(spec, spec.name)
    return build_report(str(task), str(cell), spec, ref, [r.entry for r in run.results], execution)
