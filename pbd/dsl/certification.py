"""The certification report's format: what ``pbd certify --json`` writes.

It is a published file format (``schemas/certification.schema.json``) like the
task and cell files, so it lives with them; :mod:`pbd.certify.report` fills it.
Every trial entry is a pure function of (task, cell, spec, seed): two runs of the
same seeds, on a process pool or on Ray, give identical entries. What depends on
the machine (wall times, workers, retries) is kept apart in ``execution``.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from pbd.dsl.geometry_types import Strict
from pbd.dsl.perturbation import PerturbationFile


class TrialEntry(Strict):
    """One trial: its seed, its outcome, and where and why it failed."""

    seed: int = Field(ge=0, description="the trial's seed (`pbd run ... --seed S` replays it)")
    outcome: Literal["success", "failure", "error"] = Field(
        description="error: the trial could not run (not counted for or against the task)"
    )
    pointer: str | None = Field(None, description="JSON pointer of the step that failed")
    step: str | None = Field(None, description="that step's label")
    reason: str = Field("", description="why it failed, numbers left out (groups trials)")
    message: str = Field("", description="the failure as the run reported it")
    cycle_time_s: float = Field(ge=0, description="simulated duration of the run, s")
    placement_error_m: list[float] = Field(
        default_factory=list, description="each placement's error as the camera saw it, m"
    )
    true_placement_error_m: list[float] = Field(
        default_factory=list, description="each placement's error in the sim's truth, m"
    )
    truth_beyond_tolerance: int = Field(
        0,
        ge=0,
        description="placements whose sim-truth error exceeds the tolerance they were judged "
        "against (on what the camera saw)",
    )
    magnitude: float = Field(
        ge=0, description="rms of the trial's standardised draws (0: nominal; 1: one std)"
    )
    draws: dict[str, float] = Field(default_factory=dict, description="drawn values, SI units")


class Distribution(Strict):
    """Order statistics of a sample (all null when it is empty)."""

    count: int = Field(ge=0)
    median: float | None = None
    p95: float | None = None
    worst: float | None = None


class FailureGroup(Strict):
    """Trials that failed at the same step for the same reason."""

    pointer: str | None = Field(description="JSON pointer of the step (null: no step ran)")
    step: str | None = None
    reason: str
    count: int = Field(ge=1)
    seeds: list[int] = Field(description="the seeds that reproduce it")
    replay: str = Field(description="the command that replays the first of them")


class MagnitudeBin(Strict):
    """Success among trials whose perturbation magnitude lies in [low, high)."""

    low: float
    high: float
    trials: int = Field(ge=0)
    successes: int = Field(ge=0)


class Execution(Strict):
    """How the trials ran (machine-dependent, unlike the entries)."""

    backend: Literal["pool", "ray"]
    workers: int = Field(ge=1)
    wall_time_s: float = Field(ge=0)
    trials_per_minute: float = Field(ge=0)
    median_trial_wall_s: float | None = Field(None, description="wall time of one trial, s")
    worker_retries: int | None = Field(
        None, description="trials re-run because their worker died (null: Ray does not say)"
    )


class CertificationReport(Strict):
    """A task's success rate over perturbed dry-runs, and where it fails."""

    schema_: str | None = Field(None, alias="$schema", description="JSON Schema of this file")
    schema_version: Literal[1] = 1
    kind: Literal["certification"] = "certification"
    task: str
    cell: str
    spec: PerturbationFile = Field(description="the perturbation the trials drew from")
    trials: int = Field(ge=0, description="trials that ran (errors excluded)")
    successes: int = Field(ge=0)
    errors: int = Field(0, ge=0, description="trials that could not run")
    success_rate: float | None = Field(description="successes / trials (null: no trial ran)")
    confidence_95: list[float] | None = Field(
        min_length=2, max_length=2, description="[low, high]: Wilson score interval at 95 %"
    )
    placement_error_m: Distribution = Field(description="perceived, every placement")
    true_placement_error_m: Distribution = Field(description="sim ground truth")
    successes_truth_beyond_tolerance: int = Field(
        0,
        ge=0,
        description="successful trials with a placement the camera saw within its tolerance "
        "and the sim's truth puts beyond it",
    )
    cycle_time_s: Distribution = Field(description="simulated, successful trials")
    failures: list[FailureGroup] = Field(default_factory=list, description="largest first")
    by_magnitude: list[MagnitudeBin] = Field(default_factory=list)
    entries: list[TrialEntry] = Field(default_factory=list, description="by seed")
    execution: Execution
