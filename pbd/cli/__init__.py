"""The ``pbd`` command: a thin typer app; every command lives in its own module.

Commands load lazily: ``pbd --help`` and ``pbd validate TASK`` sit in editors' save
hooks and pre-commit, and importing every command's stack (perception, the viewer,
the control kernels, Pinocchio) cost them a second. The table below names each
command, the module that registers it and its one-line help; the module is imported
only when its command runs (a test checks the table against the modules).
"""

from __future__ import annotations

import importlib
import os
import sys
from typing import Annotated, Any

# The control step multiplies 6x7 matrices: BLAS threads only add overhead
# (measured 3.7x slower sim runs with two threads). Set before numpy loads.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import typer
from typer.core import TyperGroup

from pbd import __version__

COMMANDS: dict[str, tuple[str, str]] = {
    "validate": ("validate", "Check files against the language and its semantic rules."),
    "schema": (
        "validate",
        "Write the JSON Schemas (draft 2020-12) of task, object library and cell files.",
    ),
    "run": ("run", "Run a task on a cell."),
    "compile": ("run", "Show the behaviour tree a task compiles to."),
    "perceive": (
        "perceive",
        "Detect tags and estimate object poses: from a file, a camera, or the cell's camera.",
    ),
    "view": ("view", "Serve a live 3D view of a cell until Ctrl-C."),
    "certify": (
        "certify",
        "Run a task TRIALS times on the simulated cell, each trial perturbed by its seed",
    ),
    "devices": ("devices", "Serial devices: list ports, monitor a device, run a simulator."),
    "teach": (
        "teach",
        "Teach by demonstration: teleoperate the cell, capture keyframes, save primitives.",
    ),
    "calibrate": (
        "calibrate",
        "Calibrate the camera from images of a printed tag board (and print the board).",
    ),
    "cell": ("cell", "Work cells: check that a cell file's cell is there."),
    "new": ("new", "Write a valid skeleton task, object library or cell file to start from."),
}
"""Command name -> (module under ``pbd.cli`` that registers it, the start of its help)."""


def load_command(name: str) -> Any:
    """Import the module of command ``name`` and build its command (typer's click one)."""
    module = importlib.import_module(f"pbd.cli.{COMMANDS[name][0]}")
    commands = typer.Typer(rich_markup_mode=None, pretty_exceptions_enable=False)
    module.register(commands)
    command = typer.main.get_group(commands).commands.get(name)
    if command is None:
        raise LookupError(f"pbd.cli.{COMMANDS[name][0]} registers no command {name!r}")
    return command


def _shortened(text: str, limit: int) -> str:
    """``text`` cut at a word to fit ``limit`` characters, ``...`` marking the cut (as
    click shortens a command's help in the listing)."""
    if len(text) <= limit:
        return text
    return text[: text.rfind(" ", 0, limit - 2)].rstrip(" ,:;") + "..."


class LazyCommands(TyperGroup):
    """A group whose commands are imported when they are asked for, not before."""

    def list_commands(self, ctx: Any) -> list[str]:
        return list(COMMANDS)

    def get_command(self, ctx: Any, cmd_name: str) -> Any:
        return load_command(cmd_name) if cmd_name in COMMANDS else None

    def format_commands(self, ctx: Any, formatter: Any) -> None:
        limit = formatter.width - 6 - max(len(name) for name in COMMANDS)
        rows = [(name, _shortened(text, limit)) for name, (_, text) in COMMANDS.items()]
        with formatter.section("Commands"):
            formatter.write_dl(rows)


app = typer.Typer(
    name="pbd",
    cls=LazyCommands,
    help="Cobot programming-by-demonstration: validate, compile, run and teach tasks.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # plain help: the rich one shows a flag as ``--strict <bool>``, which reads as if
    # it took a value (``--strict true`` then passes "true" on as a file name)
    rich_markup_mode=None,
)


def _print_version(asked: bool) -> None:
    if asked:
        typer.echo(f"pbd {__version__}")
        raise typer.Exit()


@app.callback()
def _options(
    version: Annotated[
        bool,
        typer.Option(
            "--version", help="print the version and exit", is_eager=True, callback=_print_version
        ),
    ] = False,
) -> None:
    """Cobot programming-by-demonstration: validate, compile, run and teach tasks."""


def _broken_plugin(exc: Exception) -> bool:
    """Whether ``exc`` says an installed step plugin is broken (imported only then)."""
    from pbd.bt.behaviours import BehaviourError
    from pbd.dsl.step_plugins import StepPluginError

    return isinstance(exc, (StepPluginError, BehaviourError))


def main() -> None:
    """Console entry point."""
    from pbd.cli.common import EXIT_USAGE

    try:
        app()
    except Exception as exc:
        if not _broken_plugin(exc):
            raise
        typer.echo(f"error: {exc}", err=True)
        sys.exit(EXIT_USAGE)
