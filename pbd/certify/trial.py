"""One certification trial: the task on the simulated cell as one seed perturbs it.

A trial drives the engine exactly as ``pbd run`` does, with two differences: the
cell it opens is the one the seed drew (:func:`pbd.certify.sample.draw_trial`),
while the engine keeps the nominal cell file (what the task was taught against:
its configurations, its clearance model); and Confirm steps are answered yes
(nobody stands at a certification). ``pbd run TASK --cell CELL --seed S
--perturb SPEC`` builds the same engine through :func:`trial_engine`, so it
replays a trial exactly.

:class:`TrialJob` is what a worker receives (plain, picklable values: a process
pool or a Ray cluster ships it); :func:`run_trial` turns it into an entry.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass
from pathlib import Path

from pbd.bt.engine import Engine, RunReport, load_cell
from pbd.bt.joint_checks import require_fitting_joints
from pbd.cell.errors import CellError
from pbd.cell.registry import open_cell, simulates_perturbations
from pbd.certify.sample import TrialDraw, draw_trial
from pbd.devices.errors import DeviceError
from pbd.dsl.certification import TrialEntry
from pbd.dsl.loader import read_file
from pbd.dsl.perturbation import PRESETS, PerturbationFile
from pbd.dsl.validate import FileReport, InvalidFiles, load_task

MAX_SIM_TIME_S = 600.0
"""A trial that has not finished after this much simulated time has failed (a hang)."""

_NUMBER = re.compile(r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


@dataclass(frozen=True)
class TrialJob:
    """Everything a worker needs to run one trial (paths must be readable there)."""

    task: str
    cell: str
    spec: dict
    """The :class:`PerturbationFile` as JSON data (workers re-validate it)."""
    seed: int


@dataclass(frozen=True)
class TrialResult:
    """A trial's entry and what it cost."""

    entry: TrialEntry
    wall_time_s: float


def load_spec(spec: str) -> PerturbationFile:
    """A preset by name, or a perturbation file (raising :class:`InvalidFiles` with
    every located error of the file)."""
    if spec in PRESETS:
        return PRESETS[spec]
    path = Path(spec)
    loaded = read_file(path, registry={"perturbation": PerturbationFile})
    if loaded.model is None or any(d.severity == "error" for d in loaded.diagnostics):
        raise InvalidFiles([FileReport(loaded.display, False, loaded.diagnostics)])
    assert isinstance(loaded.model, PerturbationFile)
    return loaded.model


def check_inputs(task: Path, cell: Path) -> None:
    """Validate the task and the cell once, before any trial (raises InvalidFiles; a
    cell no backend can perturb raises ValueError)."""
    load_task(task)
    cell_file, _, _ = load_cell(cell)
    require_fitting_joints(task, cell)
    if not simulates_perturbations(cell_file.backend):
        raise ValueError(
            f"its backend is {cell_file.backend}, a real cell: trials need a simulated one"
        )


def trial_engine(
    task_path: Path, cell_path: Path, spec: PerturbationFile, seed: int, **engine_kwargs
) -> tuple[Engine, TrialDraw]:
    """The engine of trial ``seed``: the nominal cell file, the drawn cell."""
    task, _ = load_task(task_path)
    cell_file, cell_objects, _ = load_cell(cell_path)
    draw = draw_trial(spec, cell_file, seed)
    objects = {**cell_objects, **{n: d.type for n, d in task.objects.items()}}
    cell = open_cell(draw.cell, objects, cell_path.parent, draw.perturbation)
    engine = Engine(
        task, cell_file, cell_objects, cell_dir=cell_path.parent, cell=cell, **engine_kwargs
    )
    return engine, draw


def replay_engine(task: Path, cell: Path, spec: str, seed: int, **engine_kwargs) -> Engine:
    """The engine of trial ``seed`` of ``spec`` (a preset or a file), checked as
    ``pbd certify`` checks it: what ``pbd run --seed S --perturb SPEC`` runs."""
    perturbation = load_spec(spec)
    check_inputs(task, cell)
    engine, _ = trial_engine(
        task, cell, perturbation, seed, max_sim_time=MAX_SIM_TIME_S, **engine_kwargs
    )
    return engine


def reason_of(message: str) -> str:
    """A failure message with its numbers left out, so like failures group together."""
    return _NUMBER.sub("N", message)


def entry_of(report: RunReport, draw: TrialDraw, cycle_time_s: float) -> TrialEntry:
    """The report entry of a finished run."""
    failed = [s for s in report.steps if s.status == "failure"]
    pointer = step = None
    message = ""
    if not report.success:
        message = report.failure
        if failed:
            pointer, step, message = failed[-1].pointer, failed[-1].label, failed[-1].message
    return TrialEntry(
        seed=draw.seed,
        outcome="success" if report.success else "failure",
        pointer=pointer,
        step=step,
        reason=reason_of(message),
        message=message,
        cycle_time_s=cycle_time_s,
        placement_error_m=[p["error_m"] for p in report.placements],
        true_placement_error_m=[
            p["true_error_m"] for p in report.placements if p.get("true_error_m") is not None
        ],
        truth_beyond_tolerance=sum(
            p.get("true_error_m") is not None
            and p.get("tolerance_m") is not None
            and p["true_error_m"] > p["tolerance_m"]
            for p in report.placements
        ),
        magnitude=draw.magnitude,
        draws=draw.draws,
    )


def run_trial(job: TrialJob) -> TrialResult:
    """Run one trial to its end. Faults of the cell are task failures (the engine
    reports them); inputs that cannot even build a cell make an ``error`` entry."""
    start = time.perf_counter()
    spec = PerturbationFile.model_validate(job.spec)
    try:
        engine, draw = trial_engine(
            Path(job.task), Path(job.cell), spec, job.seed,
            auto_confirm=True, max_sim_time=MAX_SIM_TIME_S,
        )  # fmt: skip
    except (InvalidFiles, ValueError, OSError, CellError, DeviceError) as exc:
        entry = TrialEntry(
            seed=job.seed, outcome="error", reason=reason_of(str(exc)), message=str(exc),
            cycle_time_s=0.0, magnitude=0.0,
        )  # fmt: skip
        return TrialResult(entry, time.perf_counter() - start)
    try:
        # The cycle starts with the run: setting the cell up (the tactile tare) takes a
        # wall-clock-dependent stretch of simulated time that is not the task's.
        begin = engine.cell.clock.now()
        report = engine.run()
        cycle = round(engine.cell.clock.now() - begin, 6)
    finally:
        engine.close()
    return TrialResult(entry_of(report, draw, cycle), time.perf_counter() - start)
