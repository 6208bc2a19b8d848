"""Trials as Ray tasks: on a local Ray instance or an existing cluster.

Ray is the scheduler (pbd writes none): each trial is one task of one CPU,
results come back as they finish (``ray.wait``), and a task whose worker dies is
run again by Ray (``max_retries``) on any node; one that keeps dying becomes an
``error`` entry, never a task failure. ``address`` ``"local"`` (the CLI's ``--ray
auto``) starts a private instance on this machine, bound to the loopback address
and without the dashboard; ``ray://HOST:PORT`` connects to a cluster, whose nodes
must have pbd installed and the task and cell files at the same paths.
"""

from __future__ import annotations

from collections.abc import Sequence

from pbd.certify.pool import MAX_ATTEMPTS, BackendRun, OnResult, crashed
from pbd.certify.trial import TrialJob, TrialResult, run_trial

LOCAL = "local"


class RayUnavailable(RuntimeError):
    """Ray is not installed (the ``cluster`` extra) or its cluster cannot be reached."""


def _ray():
    try:
        import ray
    except ImportError:
        raise RayUnavailable(
            "Ray is not installed: pip install 'pbd[cluster]' (or use the process pool)"
        ) from None
    return ray


def start_ray(address: str, num_cpus: int | None = None) -> bool:
    """Connect to (or start) Ray unless this process already is; whether it did."""
    ray = _ray()
    if ray.is_initialized():
        return False
    options: dict = {"include_dashboard": False, "log_to_driver": False}
    try:
        if address == LOCAL:
            ray.init(address=LOCAL, num_cpus=num_cpus, _node_ip_address="127.0.0.1", **options)
        else:
            ray.init(address=address, log_to_driver=False)
    except (ConnectionError, ValueError, RuntimeError) as exc:
        raise RayUnavailable(f"cannot start or reach Ray at {address!r}: {exc}") from None
    return True


def cluster_cpus() -> int:
    """CPUs of the Ray cluster this process is connected to."""
    return max(1, int(_ray().cluster_resources().get("CPU", 1)))


def run_ray(
    jobs: Sequence[TrialJob],
    on_result: OnResult = lambda _r: None,
    *,
    max_attempts: int = MAX_ATTEMPTS,
) -> BackendRun:
    """Run ``jobs`` as Ray tasks on the connected cluster (see :func:`start_ray`)."""
    ray = _ray()
    remote = ray.remote(num_cpus=1, max_retries=max_attempts - 1, retry_exceptions=False)(run_trial)
    pending = {remote.remote(job): job for job in jobs}
    results: list[TrialResult] = []
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        for ref in done:
            job = pending.pop(ref)
            try:
                result: TrialResult = ray.get(ref)
            except (ray.exceptions.WorkerCrashedError, ray.exceptions.NodeDiedError) as exc:
                result = crashed(job, max_attempts, type(exc).__name__)
            results.append(result)
            on_result(result)
    return BackendRun(results, cluster_cpus(), None)
