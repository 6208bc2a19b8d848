"""``pbd certify``: a task's success rate over many perturbed dry-runs on the sim cell."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Annotated

import typer

from pbd.cell.errors import CellError
from pbd.cli.common import EXIT_INVALID, EXIT_OK, EXIT_USAGE, fail_usage, print_invalid
from pbd.cli.output import check_output, write_output
from pbd.dsl.perturbation import PRESETS
from pbd.dsl.validate import InvalidFiles
from pbd.files import did_you_mean

PROGRESS_EVERY_S = 5.0
"""Seconds between progress lines when stderr is not a terminal (logs stay short)."""


class ProgressLine:
    """The progress line on stderr: redrawn in place on a terminal, every few s in a log."""

    def __init__(self) -> None:
        self.tty = sys.stderr.isatty()
        self.last = 0.0

    def __call__(self, progress) -> None:
        now = time.perf_counter()
        final = progress.done == progress.total
        if self.tty:
            typer.echo("\r\033[K" + progress.line(now), err=True, nl=final)
        elif final or now - self.last >= PROGRESS_EVERY_S:
            typer.echo(progress.line(now), err=True)
            self.last = now


def certify(
    task: Annotated[Path, typer.Argument(help="task file")],
    cell: Annotated[Path, typer.Option("--cell", help="cell file (a sim backend)")],
    trials: Annotated[int, typer.Option("--trials", min=1, help="number of trials (seeds)")] = 100,
    spec: Annotated[
        Path | None, typer.Option("--spec", help="perturbation file (kind: perturbation)")
    ] = None,
    preset: Annotated[
        str | None, typer.Option("--preset", help=f"named spec: {', '.join(PRESETS)}")
    ] = None,
    first_seed: Annotated[int, typer.Option("--first-seed", min=0, help="seed of trial 1")] = 0,
    workers: Annotated[
        int | None, typer.Option("--workers", min=1, help="pool processes (default: cores)")
    ] = None,
    ray: Annotated[
        str | None,
        typer.Option("--ray", help="run on Ray: auto (a local instance) or ray://HOST:PORT"),
    ] = None,
    min_success: Annotated[
        float,
        typer.Option("--min-success", min=0.0, max=1.0, help="exit 1 below this success rate"),
    ] = 1.0,
    json_path: Annotated[Path | None, typer.Option("--json", help="write the report here")] = None,
    html_path: Annotated[
        Path | None, typer.Option("--html", help="write a self-contained HTML report here")
    ] = None,
) -> None:
    """Run a task TRIALS times on the simulated cell, each trial perturbed by its seed
    (object poses and presence, camera, gripper, tactile, base calibration, control
    jitter), and report the success rate with its 95 % interval, the placement error
    and cycle time distributions, and the failures by step and reason with the seeds
    that reproduce them. Exit 0 when the success rate reaches --min-success (default:
    every trial), 1 below it or on invalid files, 2 on usage or environment errors."""
    from pbd.certify.ray_backend import LOCAL, RayUnavailable
    from pbd.certify.report import summary
    from pbd.certify.run import certify as run_certification
    from pbd.certify.trial import load_spec

    for path in (task, cell):
        if not path.is_file():
            fail_usage(f"{path}: no such file{did_you_mean(path)}")
    if spec is not None and preset is not None:
        fail_usage("give --spec FILE or --preset NAME, not both")
    if workers is not None and ray is not None:
        fail_usage("--workers sizes the local pool; with --ray the cluster decides")
    if preset is not None and preset not in PRESETS:
        fail_usage(f"unknown preset {preset!r}; known: {', '.join(PRESETS)}")
    if spec is not None and not spec.is_file():
        fail_usage(f"{spec}: no such file")
    if ray is not None and ray != "auto" and not ray.startswith("ray://"):
        fail_usage(f"--ray takes auto or ray://HOST:PORT, found {ray!r}")
    check_output(json_path, "--json")
    check_output(html_path, "--html")
    spec_ref = str(spec) if spec is not None else (preset or "nominal")
    try:
        perturbation = load_spec(spec_ref)
        report = run_certification(
            task, cell, perturbation, trials=trials, spec_ref=spec_ref, first_seed=first_seed,
            workers=workers, ray_address=None if ray is None else (LOCAL if ray == "auto" else ray),
            on_progress=ProgressLine(),
        )  # fmt: skip
    except InvalidFiles as exc:
        print_invalid(exc)
        raise typer.Exit(EXIT_INVALID) from None
    except RayUnavailable as exc:
        fail_usage(str(exc))
    except (ValueError, OSError, CellError) as exc:
        fail_usage(f"cannot certify on {cell}: {exc}")
    typer.echo(summary(report))
    if json_path is not None:
        data = report.model_dump(mode="json", by_alias=True, exclude={"schema_"})
        write_output(json_path, json.dumps(data, indent=2) + "\n", "the certification report")
    if html_path is not None:
        from pbd.certify.html import render_html

        write_output(html_path, render_html(report), "the HTML report")
    if report.success_rate is None:
        raise typer.Exit(EXIT_USAGE)
    raise typer.Exit(EXIT_OK if report.success_rate >= min_success else EXIT_INVALID)


def register(app: typer.Typer) -> None:
    app.command()(certify)
