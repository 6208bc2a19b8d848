"""The ``pbd`` command: a thin typer app; every command lives in its own module."""

from __future__ import annotations

import typer

from pbd.cli import devices as _devices
from pbd.cli import run as _run
from pbd.cli import validate as _validate

app = typer.Typer(
    name="pbd",
    help="Cobot programming-by-demonstration: validate, compile, run and teach tasks.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

_validate.register(app)
_run.register(app)
_devices.register(app)


def main() -> None:
    """Console entry point."""
    app()
