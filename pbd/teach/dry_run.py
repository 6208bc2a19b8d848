"""The demonstrated task run once on the simulated cell, before anyone calls it done.

A task that validates can still fail on the cell (a look from where nothing is in
view, a target no step perceived), so the demonstration is not finished until the
task it wrote has run: :func:`dry_run` runs it on the simulated cell, from the cell
file's starting scene (the demonstration's own start), and says how it ended.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pbd.bt.engine import Engine, load_cell
from pbd.cell.registry import simulates_perturbations
from pbd.dsl.validate import InvalidFiles

MAX_SIM_TIME_S = 600.0
"""A demonstrated task that has not finished in this much simulated time has failed."""


@dataclass(frozen=True)
class DryRun:
    """How the dry run ended."""

    success: bool
    message: str
    """What ran (steps, simulated time) or where and why it failed."""


def dry_run(task: Path, cell: Path) -> DryRun:
    """Run ``task`` on ``cell`` (a simulated cell file) to the end; never raises for a
    task that fails, only for a cell that is not simulated (ValueError)."""
    backend = load_cell(cell)[0].backend
    if not simulates_perturbations(backend):
        raise ValueError(f"{cell} is a {backend} cell, not a simulated one")
    try:
        engine = Engine.load(task, cell, auto_confirm=True, max_sim_time=MAX_SIM_TIME_S)
    except InvalidFiles as exc:
        return DryRun(False, f"the task does not load: {str(exc).splitlines()[0]}")
    with engine:
        report = engine.run()
    if report.success:
        steps = sum(1 for s in report.steps if s.status == "success")
        return DryRun(True, f"ran to the end: {steps} steps in {report.sim_time_s:.1f} s simulated")
    failed = [s for s in report.steps if s.status == "failure"]
    where = f"step {failed[-1].label!r}: {failed[-1].message}" if failed else report.failure
    return DryRun(False, f"failed at {where}")
