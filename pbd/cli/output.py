"""Every file a command writes: checked before the work starts, written whole, reported.

A command calls :func:`check_output` for each output path as soon as it has
parsed its options, so an unwritable place (``/proc/r.json``, an existing
directory, a missing folder) is a usage error (exit 2) before a task runs for
minutes, not a traceback after it. :func:`write_output` then writes through a
temporary file in the same directory and a rename (readers never see half a
file), removes the temporary file on every failure, gives the file the mode the
user's umask asks for (``mkstemp`` alone would leave it 0600), and says where
it wrote on stderr (stdout may be a JSON document).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import typer

from pbd.cli.common import fail_usage


class OutputError(OSError):
    """A path a command cannot write, with the reason in words."""


def current_umask() -> int:
    """The process's umask, read without changing it (``os.umask`` can only swap it)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)  # no /proc: swap and restore (one thread does this at start-up)
    os.umask(mask)
    return mask


def writable_problem(path: Path) -> str | None:
    """Why ``path`` cannot be written as a file, or None. Missing folders are fine when
    they can be made (the writer makes them); the deepest existing one is probed with a
    real temporary file (permission bits mean little to root, and /proc refuses files)."""
    if path.is_dir():
        return "is a directory (give a file name)"
    parent = path.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        return f"{parent} is not a folder"
    if path.exists() and not os.access(path, os.W_OK):
        return "is not writable"
    try:
        fd, probe = tempfile.mkstemp(dir=parent, prefix=f".{path.name}.", suffix=".probe")
    except OSError as exc:
        return f"cannot create files in {parent} ({exc.strerror or exc})"
    os.close(fd)
    os.unlink(probe)
    return None


def write_atomic(path: Path, data: str | bytes) -> None:
    """Write ``data`` to ``path`` whole (temporary file + rename) with the umask's mode.

    Raises :class:`OutputError`; the temporary file never survives a failure.
    """
    problem = writable_problem(path)
    if problem is not None:
        raise OutputError(f"{path}: {problem}")
    raw = data.encode("utf-8") if isinstance(data, str) else data
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{path}: {exc.strerror or exc}") from exc
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(raw)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, 0o666 & ~current_umask())
        os.replace(tmp, path)
    except BaseException as exc:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise OutputError(f"{path}: {exc.strerror or exc}") from exc
        raise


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
