"""``pbd validate`` and ``pbd schema``."""

from __future__ import annotations

import json
from enum import Enum
from pathlib import Path
from typing import Annotated

import typer

from pbd.bt.cell_checks import cell_checks
from pbd.bt.clearance_check import clearance_check
from pbd.bt.joint_checks import configuration_check
from pbd.bt.reachability import reachability_check
from pbd.cli.common import EXIT_INVALID, EXIT_OK, fail_usage
from pbd.dsl.schema import write_schemas
from pbd.dsl.validate import validate_paths


class OutputFormat(str, Enum):
    text = "text"
    json = "json"


def validate(
    files: Annotated[list[Path], typer.Argument(help="task, object library or cell files")],
    strict: Annotated[bool, typer.Option("--strict", help="warnings fail too")] = False,
    output: Annotated[
        OutputFormat, typer.Option("--format", help="text lines or one JSON object")
    ] = OutputFormat.text,
    cell: Annotated[
        Path | None, typer.Option("--cell", help="also check reach and clearance on this cell")
    ] = None,
) -> None:
    """Check files against the language and its semantic rules.

    A cell file's robot block is checked against the robot (model, frames, joints).
    With --cell, every grasp and place frame of the tasks must also be reachable
    at the cell's object poses, keep the gripper and what it holds clear of the
    table and the other objects, and every joint vector and named configuration
    must fit the cell's robot. Exit 0 when every file is valid, 1 when one is
    not, 2 on usage errors.
    """
    for path in [*files, *([cell] if cell else [])]:
        if not path.is_file():
            fail_usage(f"{path}: no such file")
    given = [*files, *([cell] if cell else [])]
    # the robot checks first: reachability and clearance skip a cell that has errors
    checks = [cell_checks(path) for path in given]
    if cell:
        checks += [reachability_check(path, cell) for path in files]
        checks += [clearance_check(path, cell) for path in files]
        checks += [configuration_check(files, cell, include_cell=False)]
    reports = validate_paths(given, strict=strict, extra_checks=checks)
    if output is OutputFormat.json:
        typer.echo(json.dumps({"files": [r.as_json() for r in reports]}, indent=2))
    else:
        for report in reports:
            for d in report.diagnostics:
                typer.echo(d.format_text())
        bad = sum(not r.valid for r in reports)
        errors = sum(d.severity == "error" for r in reports for d in r.diagnostics)
        warnings = sum(d.severity == "warning" for r in reports for d in r.diagnostics)
        verdict = "all valid" if not bad else f"{bad} invalid"
        typer.echo(
            f"{len(reports)} file(s) checked: {verdict}; {errors} error(s), {warnings} warning(s)",
            err=True,
        )
    raise typer.Exit(EXIT_OK if all(r.valid for r in reports) else EXIT_INVALID)


def schema(
    out: Annotated[Path, typer.Option("--out", help="directory to write into")] = Path("schemas"),
) -> None:
    """Write the JSON Schemas (draft 2020-12) of task, object library and cell files."""
    try:
        written = write_schemas(out)
    except OSError as exc:
        fail_usage(f"cannot write schemas into {out}: {exc.strerror}")
    for path in written:
        typer.echo(str(path))


def register(app: typer.Typer) -> None:
    app.command()(validate)
    app.command()(schema)
