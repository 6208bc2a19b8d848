"""Child processes of the backend: a fresh interpreter joined to this one by a socket pair.

Not ``multiprocessing``'s spawn, which re-runs the caller's main module (and so
fails in any script without a ``__main__`` guard): the child runs
``python -m pbd.cell.franka.child FD``, receives ``(target, args)`` on the
connection and calls ``target(conn, *args)``. When the parent goes away the
connection reaches EOF and the child ends.

A child never prints a traceback: the parent reports what went wrong, to the user,
once. A parent that gave up (no robot at the address: it closed the connection while
the child was starting) leaves the child nobody to tell, so it ends quietly; any other
failure is sent to the parent as ``("fault", sentence)`` where the connection still
holds, and the child exits 1.
"""

from __future__ import annotations

import importlib
import socket
import subprocess
import sys
from multiprocessing.connection import Connection
from typing import Any


def start(
    target: str, *args: Any, fds: tuple[int, ...] = ()
) -> tuple[subprocess.Popen[bytes], Connection]:
    """Run ``module:function`` in a child process; returns it and the parent's connection.

    ``fds`` are inherited under the same numbers (e.g. an eventfd named in ``args``)."""
    parent, child = socket.socketpair()
    fd = child.fileno()
    process = subprocess.Popen(
        [sys.executable, "-m", "pbd.cell.franka.child", str(fd)],
        pass_fds=(fd, *fds),
        stdin=subprocess.DEVNULL,
    )
    child.close()
    conn = Connection(parent.detach())
    conn.send((target, args))
    return process, conn


def stop(process: subprocess.Popen[bytes], timeout_s: float) -> None:
    """Wait for the child to end; terminate it (by its PID) if it does not."""
    try:
        process.wait(timeout_s)
    except subprocess.TimeoutExpired:
        process.terminate()
        try:
            process.wait(2.0)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(2.0)


PARENT_GONE = (EOFError, BrokenPipeError, ConnectionResetError, KeyboardInterrupt)
"""How a child learns that its parent went away (a Ctrl-C reaches the whole group too)."""


def main() -> None:
    conn = Connection(int(sys.argv[1]))
    target = "the child process"
    try:
        target, args = conn.recv()
        module, function = target.split(":")
        getattr(importlib.import_module(module), function)(conn, *args)
    except PARENT_GONE:
        return
    except Exception as exc:  # the parent reports it: no traceback here
        try:
            conn.send(("fault", f"{target}: {type(exc).__name__}: {exc}"))
        except (OSError, *PARENT_GONE):
            pass
        sys.exit(1)


if __name__ == "__main__":
    main()
