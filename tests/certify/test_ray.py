"""Certification on a local Ray instance (2 CPUs, loopback, no dashboard): the same
report entries as the process pool for the same seeds, and a worker killed mid-trial
is retried by Ray, never counted as a task failure."""

from __future__ import annotations

import os
import signal
import threading
import time

import pytest

ray = pytest.importorskip("ray")

from pbd.certify.ray_backend import run_ray, start_ray  # noqa: E402
from pbd.certify.run import certify  # noqa: E402
from pbd.certify.trial import TrialJob, load_spec  # noqa: E402

from .conftest import TRIALS  # noqa: E402

pytestmark = pytest.mark.timeout(600)


@pytest.fixture(scope="module")
def local_ray():
    assert start_ray("local", num_cpus=2)
    yield
    ray.shutdown()


def test_ray_gives_the_pools_report_for_the_same_seeds(local_ray, fragile, spec_file, fragile_pool):
    task, cell = fragile
    report = certify(task, cell, load_spec(str(spec_file)), trials=TRIALS, ray_address="local")
    assert report.execution.backend == "ray"
    assert [e.model_dump() for e in report.entries] == [
        e.model_dump() for e in fragile_pool.entries
    ]
    assert report.failures == fragile_pool.failures
    assert report.confidence_95 == fragile_pool.confidence_95


def _trial_workers() -> list[int]:
    """Pids of this process's descendants that run a trial right now (Ray names them)."""
    import psutil  # Ray ships it

    return [
        p.pid
        for p in psutil.Process(os.getpid()).children(recursive=True)
        if "ray::run_trial" in " ".join(p.cmdline() or [])
    ]


def test_a_ray_worker_killed_mid_trial_is_retried(local_ray, fragile, spec_file, fragile_pool):
    task, cell = fragile
    spec = load_spec(str(spec_file)).model_dump(mode="json", by_alias=True, exclude_none=True)
    jobs = [TrialJob(str(task), str(cell), spec, seed) for seed in range(3)]
    outcome = {}
    worker = threading.Thread(target=lambda: outcome.setdefault("run", run_ray(jobs)))
    worker.start()
    deadline, victims = time.monotonic() + 120, []
    while not victims and time.monotonic() < deadline:
        victims = _trial_workers()
        time.sleep(0.2)
    assert victims, "no Ray worker ran a trial"
    time.sleep(1.0)  # well into the trial
    os.kill(victims[0], signal.SIGKILL)
    worker.join(400)
    assert not worker.is_alive()
    entries = {r.entry.seed: r.entry for r in outcome["run"].results}
    assert sorted(entries) == [0, 1, 2]
    reference = {e.seed: e for e in fragile_pool.entries}
    for seed, entry in entries.items():
        assert entry.outcome != "error", entry.message
        assert entry.model_dump() == reference[seed].model_dump()
