"""Every file a command writes: checked before the work starts, written whole, reported.

A command calls :func:`check_output` for each output path as soon as it has
parsed its options, so an unwritable place (``/proc/r.json``, an existing
directory, a missing folder) is a usage error (exit 2) before a task runs for
minutes, not a traceback after it. :func:`write_output` then writes it with
:func:`pbd.files.write_atomic` (whole or not at all, the umask's mode) and says
where it wrote on stderr (stdout may be a JSON document).
"""

from __future__ import annotations

from pathlib import Path

import typer

from pbd.cli.common import fail_usage
from pbd.files import OutputError, writable_problem, write_atomic


def check_output(path: Path | None, option: str) -> None:
    """Exit 2 now when ``path`` (given with ``option``) could not be written later."""
    if path is None:
        return
    problem = writable_problem(path)
    if problem is not None:
        fail_usage(f"{option} {path}: {problem}")


def write_output(path: Path, data: str | bytes, what: str) -> None:
    """Write one output file and say so (``wrote the run report: r.json``); exit 2 if the
    place became unwritable since :func:`check_output`."""
    try:
        write_atomic(path, data)
    except OutputError as exc:
        fail_usage(f"cannot write {what}: {exc}")
    typer.echo(f"wrote {what}: {path}", err=True)
