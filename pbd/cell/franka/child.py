"""Child processes of the backend: a fresh interpreter joined to this one by a socket pair.

Not ``multiprocessing``'s spawn, which re-runs the caller's main module (and so
fails in any script without a ``__main__`` guard): the child runs
``python -m pbd.cell.franka.child FD``, receives ``(target, args)`` on the
connection and calls ``target(conn, *args)``. When the parent goes away the
connection reaches EOF and the child ends.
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


def main() -> None:
    conn = Connection(int(sys.argv[1]))
    try:
        target, args = conn.recv()
    except EOFError:
        return
    module, function = target.split(":")
    getattr(importlib.import_module(module), function)(conn, *args)


if __name__ == "__main__":
    main()
