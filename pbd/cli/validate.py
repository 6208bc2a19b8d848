"""``pbd validate`` and ``pbd schema``."""

from __future__ import annotations

import json
from enum import Enum
from pathlib import Path
from typing import Annotated

import typer

from pbd.cli.common import EXIT_INVALID, EXIT_OK, fail_usage
from pbd.cli.output import write_output
from pbd.dsl.cell import CellFile
from pbd.dsl.validate import ExtraCheck, validate_paths
from pbd.dsl.workspace import Workspace
from pbd.files import did_you_mean, writable_problem


class OutputFormat(str, Enum):
    text = "text"
    json = "json"


def validate(
    files: Annotated[
        list[Path],
        typer.Argument(help="task, object library or cell files, or folders of .json files"),
    ],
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
    table and the other objects, every motion between them must keep the whole
    arm clear of the table, the obstacles and the objects (transfers the straight
    joint motion cannot make are planned, and listed), and every joint vector and
    named configuration must fit the cell's robot. Exit 0 when every file is valid, 1 when one is
    not, 2 on usage errors.
    """
    files = expand_folders(files)
    if cell is not None and not cell.is_file():
        fail_usage(f"{cell}: no such file{did_you_mean(cell)}")
    given = [*files, *([cell] if cell else [])]
    # the robot checks first: reachability and clearance skip a cell that has errors
    checks = [robot_check(path) for path in given]
    if cell:
        # the robot's stack (Pinocchio, the IK) loads only for the checks that need it
        from pbd.bt.clearance_check import clearance_check
        from pbd.bt.joint_checks import configuration_check
        from pbd.bt.motion_check import MotionReport, motion_check
        from pbd.bt.reachability import reachability_check
        from pbd.dsl.type_overlap import type_overlap_check

        motions = MotionReport()
        checks += [reachability_check(path, cell) for path in files]
        checks += [clearance_check(path, cell) for path in files]
        checks += [motion_check(path, cell, motions) for path in files]
        checks += [configuration_check(files, cell, include_cell=False)]
        checks += [type_overlap_check(files, cell)]
    reports = validate_paths(given, strict=strict, extra_checks=checks)
    planned = motions.planned if cell else []
    if output is OutputFormat.json:
        document: dict = {"files": [r.as_json() for r in reports]}
        if cell:
            document["motions"] = {
                "checked": motions.motions,
                "planned": [{"file": f, "pointer": p, "motion": m} for f, p, m in planned],
            }
        typer.echo(json.dumps(document, indent=2))
    else:
        for report in reports:
            for d in report.diagnostics:
                typer.echo(d.format_text())
        for file, pointer, motion in planned:
            typer.echo(f"{file}: {pointer}: planned[transfer]: {motion}")
        bad = sum(not r.valid for r in reports)
        errors = sum(d.severity == "error" for r in reports for d in r.diagnostics)
        warnings = sum(d.severity == "warning" for r in reports for d in r.diagnostics)
        verdict = "all valid" if not bad else f"{bad} invalid"
        typer.echo(
            f"{checked_files(given, reports)}: {verdict}; {errors} error(s), {warnings} warning(s)",
            err=True,
        )
    raise typer.Exit(EXIT_OK if all(r.valid for r in reports) else EXIT_INVALID)


def robot_check(path: Path) -> ExtraCheck:
    """The robot checks of a cell file (:func:`pbd.bt.cell_checks.cell_checks`), loaded only
    for a cell file: a task or an object library validates without the robot's stack."""

    def check(ws: Workspace) -> None:
        if isinstance(ws.load(path).model, CellFile):
            from pbd.bt.cell_checks import cell_checks

            cell_checks(path)(ws)

    return check


def expand_folders(paths: list[Path]) -> list[Path]:
    """The files to check: each file as given, each folder's ``*.json`` files sorted."""
    files: list[Path] = []
    for path in paths:
        if path.is_dir():
            found = sorted(p for p in path.glob("*.json") if p.is_file())
            if not found:
                fail_usage(f"{path}: a folder with no .json files")
            files += found
        elif path.is_file():
            files.append(path)
        else:
            fail_usage(f"{path}: no such file{did_you_mean(path)}")
    return files


def checked_files(given: list[Path], reports) -> str:
    """``1 file checked (and 2 it includes: objects/trays.json, ...)``."""
    named = {str(p) for p in given}
    mine = [r.file for r in reports if r.file in named]
    included = [r.file for r in reports if r.file not in named]
    text = f"{len(mine)} file{'s' if len(mine) != 1 else ''} checked"
    if included:
        text += f" (and {len(included)} included: {', '.join(included)})"
    return text


def schema(
    out: Annotated[Path, typer.Option("--out", help="directory to write into")] = Path("schemas"),
) -> None:
    """Write the JSON Schemas (draft 2020-12) of task, object library and cell files."""
    from pbd.dsl.schema import render_schemas

    texts = render_schemas()
    for name in texts:
        problem = writable_problem(out / name)
        if problem is not None:
            fail_usage(f"cannot write schemas into {out}: {problem}")
    for name, text in texts.items():
        write_output(out / name, text, "a schema")


def register(app: typer.Typer) -> None:
    app.command()(validate)
    app.command()(schema)
