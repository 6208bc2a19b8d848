"""``pbd cell check CELL``: open the cell a cell file describes and report its state.

Exit 0 when the cell opened and reports no errors, 1 when the file is invalid
or the robot reports errors, 2 when the cell cannot be reached or built.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from pbd.bt.engine import load_cell
from pbd.cell.errors import CellError
from pbd.cell.registry import open_cell
from pbd.cli.common import EXIT_INVALID, fail_usage, print_invalid
from pbd.dsl.validate import InvalidFiles

cell_app = typer.Typer(
    help="Work cells: check that a cell file's cell is there.", no_args_is_help=True
)


def _state(cell) -> dict[str, object]:
    arm = cell.arm.state()
    info: dict[str, object] = {"cell": cell.name, "time_s": arm.time}
    describe = getattr(cell, "describe", None)
    if describe is not None:
        info.update(describe())
    info["q_rad"] = [round(float(v), 5) for v in arm.q]
    info["tcp_xyz_m"] = [round(float(v), 5) for v in cell.arm.tcp_pose()[:3, 3]]
    g = cell.gripper.status()
    info["gripper"] = {"width_m": round(g.width_m, 5), "fault": g.fault}
    return info


@cell_app.command("check")
def check(
    cell_path: Annotated[Path, typer.Argument(help="cell file")],
    as_json: Annotated[bool, typer.Option("--json", help="machine-readable output")] = False,
) -> None:
    """Connect to the cell, print its state, versions and errors."""
    if not cell_path.is_file():
        fail_usage(f"no such cell file: {cell_path}")
    try:
        cell_file, objects, _ = load_cell(cell_path)
    except InvalidFiles as exc:
        print_invalid(exc)
        raise typer.Exit(EXIT_INVALID) from None
    try:
        cell = open_cell(cell_file, objects, cell_path.parent)
    except (CellError, ValueError, OSError) as exc:
        fail_usage(f"cannot open the cell of {cell_path}: {exc}")
    try:
        info = _state(cell)
    except CellError as exc:
        fail_usage(f"cell {cell_file.name}: {exc}")
    finally:
        cell.close()
    if as_json:
        typer.echo(json.dumps(info, indent=1, default=lambda o: np.asarray(o).tolist()))
    else:
        for key, value in info.items():
            typer.echo(f"{key:20s} {value}")
    if info.get("has_errors"):
        raise typer.Exit(EXIT_INVALID)


def register(app: typer.Typer) -> None:
    app.add_typer(cell_app, name="cell")
