"""The ``pbd`` command: a thin typer app; every command lives in its own module."""

from __future__ import annotations

import os

# The control step multiplies 6x7 matrices: BLAS threads only add overhead
# (measured 3.7x slower sim runs with two threads). Set before numpy loads.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import typer

from pbd.cli import calibrate as _calibrate
from pbd.cli import cell as _cell
from pbd.cli import certify as _certify
from pbd.cli import devices as _devices
from pbd.cli import perceive as _perceive
from pbd.cli import run as _run
from pbd.cli import teach as _teach
from pbd.cli import validate as _validate
from pbd.cli import view as _view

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
_perceive.register(app)
_view.register(app)
_teach.register(app)
_calibrate.register(app)
_cell.register(app)
_certify.register(app)


def main() -> None:
    """Console entry point."""
    app()
