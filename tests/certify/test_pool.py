"""Certification on the process pool: a fragile task is caught, trials repeat exactly,
and a worker that dies mid-trial costs a retry, never a task failure."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import threading
from functools import partial

from pbd.certify.pool import run_pool
from pbd.certify.trial import TrialJob, load_spec, run_trial

from .conftest import TRIALS
from .helpers import GRASP_POINTER, gated_trial


def test_a_fragile_grasp_certifies_measurably_lower_and_fails_at_the_grasp(
    fragile_pool, robust_pool
):
    assert robust_pool.trials == fragile_pool.trials == TRIALS
    assert robust_pool.successes == TRIALS
    assert fragile_pool.successes <= TRIALS - 2
    assert fragile_pool.success_rate < robust_pool.success_rate
    low, high = fragile_pool.confidence_95
    assert low < fragile_pool.success_rate < high
    assert fragile_pool.failures, "the failures are grouped"
    for group in fragile_pool.failures:
        assert group.pointer == GRASP_POINTER
        assert group.step == "grasp the tray"
        assert "--seed" in group.replay and str(group.seeds[0]) in group.replay
    seeds = sorted(s for g in fragile_pool.failures for s in g.seeds)
    assert seeds == [e.seed for e in fragile_pool.entries if e.outcome == "failure"]
    assert fragile_pool.execution.worker_retries == 0


def test_a_trial_run_again_gives_the_identical_entry(fragile, spec_file, fragile_pool):
    task, cell = fragile
    spec = load_spec(str(spec_file)).model_dump(mode="json", by_alias=True, exclude_none=True)
    failed = next(e for e in fragile_pool.entries if e.outcome == "failure")
    again = run_trial(TrialJob(str(task), str(cell), spec, failed.seed)).entry
    assert again == failed


def test_a_worker_killed_mid_trial_is_retried_not_failed(
    fragile, spec_file, fragile_pool, tmp_path
):
    task, cell = fragile
    spec = load_spec(str(spec_file)).model_dump(mode="json", by_alias=True, exclude_none=True)
    jobs = [TrialJob(str(task), str(cell), spec, seed) for seed in range(4)]
    outcome = {}
    gate = socket.socket(socket.AF_UNIX)
    gate.bind(str(tmp_path / "gate"))
    gate.listen(8)
    gate.settimeout(240)

    def run() -> None:
        outcome["run"] = run_pool(jobs, 2, runner=partial(gated_trial, str(tmp_path / "gate")))

    def let_every_trial_go() -> None:
        gate.settimeout(None)
        with contextlib.suppress(OSError):  # the gate closed: the pool is done
            while True:
                waiting, _ = gate.accept()
                with waiting:
                    waiting.makefile().readline()  # its pid
                    waiting.sendall(b"g")

    worker = threading.Thread(target=run)
    worker.start()
    try:
        first, _ = gate.accept()  # a worker is inside a trial, held there
        with first:
            os.kill(int(first.makefile().readline()), signal.SIGKILL)
        releaser = threading.Thread(target=let_every_trial_go, daemon=True)
        releaser.start()
        worker.join(300)
    finally:
        gate.close()
    assert not worker.is_alive()
    result = outcome["run"]
    assert result.retries >= 1
    by_seed = {r.entry.seed: r.entry for r in result.results}
    assert sorted(by_seed) == [0, 1, 2, 3]
    assert all(e.outcome != "error" for e in by_seed.values())
    reference = {e.seed: e for e in fragile_pool.entries}
    for seed, entry in by_seed.items():
        assert entry.model_dump() == reference[seed].model_dump(), f"trial {seed} changed"
