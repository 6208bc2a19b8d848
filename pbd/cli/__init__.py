"""The ``pbd`` command: a thin typer app; every command lives in its own module."""

from __future__ import annotations

import os
import sys

# The control step multiplies 6x7 matrices: BLAS threads only add overhead
# (measured 3.7x slower sim runs with two threads). Set before numpy loads.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from typing import Annotated

import typer

from pbd import __version__
from pbd.bt.behaviours import BehaviourError
from pbd.cli import calibrate as _calibrate
from pbd.cli import cell as _cell
from pbd.cli import certify as _certify
from pbd.cli import devices as _devices
from pbd.cli import perceive as _perceive
from pbd.cli import run as _run
from pbd.cli import teach as _teach
from pbd.cli import validate as _validate
from pbd.cli import view as _view
from pbd.cli.common import EXIT_USAGE
from pbd.dsl.step_plugins import StepPluginError

app = typer.Typer(
    name="pbd",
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


_validate.register(app)
_run.register(app)
_devices.register(app)
_perceive.register(app)
_view.register(app)
_teach.register(app)
_calibrate.register(app)
_cell.register(app)
_certify.register(app)


def main() -> None:
    """Console entry point."""
    try:
        app()
    except (StepPluginError, BehaviourError) as exc:  # an installed plugin is broken
        typer.echo(f"error: {exc}", err=True)
        sys.exit(EXIT_USAGE)
