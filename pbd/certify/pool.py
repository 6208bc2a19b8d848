"""Trials on a local process pool, with trials whose worker died run again.

The standard library's :class:`~concurrent.futures.ProcessPoolExecutor` breaks as a
whole when one worker dies (killed, out of memory, a crash in native code): every
trial still in it fails with ``BrokenProcessPool``. So at most ``workers`` trials are
in the pool at once, and after a break the pool is rebuilt and the trials that were
in it are submitted again; a trial whose worker died ``max_attempts`` times becomes
an ``error`` entry (never a task failure). Workers are spawned, not forked: the
parent may hold threads (the tactile link's) that a fork would copy half-way.
"""

from __future__ import annotations

import multiprocessing
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass

from pbd.certify.trial import TrialJob, TrialResult, run_trial
from pbd.dsl.certification import TrialEntry

MAX_ATTEMPTS = 3
"""Runs of one trial before a dying worker makes it an error entry."""

OnResult = Callable[[TrialResult], None]
Runner = Callable[[TrialJob], TrialResult]
"""What a worker calls with a job: :func:`run_trial`, or (in tests) a wrapper of it that
must be picklable (a module-level function or a partial of one)."""


@dataclass
class BackendRun:
    """What a backend returns: the results (in completion order) and its retries."""

    results: list[TrialResult]
    workers: int
    retries: int | None


def crashed(job: TrialJob, attempts: int, why: str) -> TrialResult:
    """The entry of a trial whose worker kept dying."""
    message = f"the worker running this trial died {attempts} time(s): {why}"
    entry = TrialEntry(
        seed=job.seed, outcome="error", reason=message, message=message,
        cycle_time_s=0.0, magnitude=0.0,
    )  # fmt: skip
    return TrialResult(entry, 0.0)


def run_pool(
    jobs: Sequence[TrialJob],
    workers: int,
    on_result: OnResult = lambda _r: None,
    *,
    max_attempts: int = MAX_ATTEMPTS,
    runner: Runner = run_trial,
) -> BackendRun:
    """Run ``jobs`` on ``workers`` spawned processes; ``on_result`` sees each as it ends."""
    queue = list(reversed(jobs))
    attempts: dict[int, int] = {}
    results: list[TrialResult] = []
    retries = 0
    context = multiprocessing.get_context("spawn")
    while queue:
        with ProcessPoolExecutor(workers, mp_context=context) as pool:
            running: dict[Future, TrialJob] = {}
            lost: list[TrialJob] = []
            while queue or running:
                while queue and len(running) < workers:
                    job = queue.pop()
                    attempts[job.seed] = attempts.get(job.seed, 0) + 1
                    running[pool.submit(runner, job)] = job
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                broken = False
                for future in done:
                    job = running.pop(future)
                    try:
                        result = future.result()
                    except BrokenProcessPool:
                        lost.append(job)
                        broken = True
                        continue
                    results.append(result)
                    on_result(result)
                if broken:
                    lost.extend(running.values())
                    break
        for job in lost:
            if attempts[job.seed] >= max_attempts:
                result = crashed(job, attempts[job.seed], "the process pool broke")
                results.append(result)
                on_result(result)
            else:
                retries += 1
                queue.append(job)
        if lost:
            time.sleep(0.1)  # let the dead worker's siblings exit before a new pool
    return BackendRun(results, workers, retries)
