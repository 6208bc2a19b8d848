"""One way to write a file: whole or not at all, with the user's umask, checked first.

Every file pbd writes (reports, graphs, calibrations, edited task and cell files,
recordings' side files) goes through :func:`write_atomic`: a temporary file in
the same folder, an optional check of that temporary file (an edited cell file
must still validate), then a rename, so a reader sees the old file or the whole
new one. The temporary file never survives a failure, and the file gets the mode
the user's umask asks for (``mkstemp`` alone would leave it 0600).
:func:`writable_problem` lets a command refuse an unwritable place before it
starts long work (the writer itself does not probe: its own temporary file is the test).
"""

from __future__ import annotations

import difflib
import os
import tempfile
from collections.abc import Callable
from pathlib import Path


class OutputError(OSError):
    """A path that cannot be written, with the reason in words."""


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


def write_atomic(
    path: str | Path, data: str | bytes, *, check: Callable[[Path], None] | None = None
) -> None:
    """Write ``data`` to ``path`` whole (temporary file + rename) with the umask's mode.

    ``check`` is called with the temporary file before the rename; what it raises
    leaves ``path`` as it was. Raises :class:`OutputError` for a place that cannot
    be written; the temporary file never survives a failure.
    """
    path = Path(path)
    if path.is_dir():  # os.replace would say only "Is a directory"
        raise OutputError(f"{path}: is a directory (give a file name)")
    raw = data.encode("utf-8") if isinstance(data, str) else data
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(
            dir=path.parent, prefix=f".{path.name}.", suffix=path.suffix
        )
    except OSError as exc:
        raise OutputError(f"{path}: {exc.strerror or exc}") from exc
    tmp = Path(tmp_name)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(raw)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, 0o666 & ~current_umask())
        if check is not None:
            check(tmp)
        os.replace(tmp, path)
    except OSError as exc:
        raise OutputError(f"{path}: {exc.strerror or exc}") from exc
    finally:
        tmp.unlink(missing_ok=True)


def did_you_mean(path: Path, written_as: Path | None = None) -> str:
    """A hint for a file that is not there: `` (did you mean 'x.json'?)`` when a name in
    its folder is close to it (a typo, a wrong suffix), the folder named when it is
    missing itself, else ``""``. ``written_as``: the path as the user wrote it (relative
    to something else), so the suggestion reads the same way."""
    shown = written_as if written_as is not None else path
    try:
        names = [p.name for p in path.parent.iterdir()]
    except OSError:
        return f" (there is no folder {shown.parent.as_posix()!r})"
    close = difflib.get_close_matches(path.name, names, n=1, cutoff=0.6)
    if not close:
        return ""
    return f" (did you mean {(shown.parent / close[0]).as_posix()!r}?)"
