"""Exit codes and error reporting shared by every CLI command.

Exit codes (documented in the README): 0 ok, 1 invalid input or task failed,
2 usage or environment error.
"""

from __future__ import annotations

import sys
import threading
from typing import NoReturn

import typer

EXIT_OK = 0
EXIT_INVALID = 1
EXIT_USAGE = 2


def fail_usage(message: str) -> NoReturn:
    """Report a usage or environment error on stderr and exit with code 2."""
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(EXIT_USAGE)


def print_invalid(exc) -> None:
    """Print the located errors of an :class:`~pbd.dsl.validate.InvalidFiles` on stderr."""
    for report in exc.reports:
        for d in report.diagnostics:
            if d.severity == "error":
                typer.echo(d.format_text(), err=True)


def stdout_is_terminal() -> bool:
    """Whether live progress can be drawn (not when piped or in CI)."""
    return sys.stdout.isatty()


def warm_kernels() -> None:
    """Load the compiled perception and control kernels before a command starts its
    work, and say so on stderr when that means compiling them (the first use after
    installing). Imported here: the commands that need no kernels must not load them."""
    from pbd.control.warmup import warm_up as warm_control
    from pbd.perception.warmup import warm_up as warm_perception_kernels

    notice = threading.Timer(
        1.0,
        lambda: typer.echo(
            "pbd: compiling the perception and control kernels (once after installing, 5-10 s)...",
            err=True,
        ),
    )
    notice.start()
    try:
        warm_perception_kernels()
        warm_control()
    finally:
        notice.cancel()
