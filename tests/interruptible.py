"""A ``pbd`` command started as a terminal starts it: Ctrl-C (SIGINT) interrupts it.

A process started with SIGINT ignored passes that on to every child (POSIX: a
background job of a non-interactive shell ignores SIGINT, and CI launchers and
``nohup`` jobs run so), and Python then installs no KeyboardInterrupt handler: a test
that ends ``pbd view`` or ``pbd teach`` with SIGINT would wait for it forever. Measured:
7 such tests timed out in a suite started from a script's background job, none when the
same suite ran in the foreground. The child restores Python's own handler first.
"""

from __future__ import annotations

import signal
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager

PBD = [
    sys.executable,
    "-c",
    "import signal; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "from pbd.cli import main; main()",
]
"""argv prefix of a ``pbd`` command that Ctrl-C (SIGINT) interrupts, as on a terminal."""


@contextmanager
def reaped(proc: subprocess.Popen) -> Iterator[subprocess.Popen]:
    """``proc``, killed on the way out if it still runs (a failed test leaves no process)."""
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def interrupt(proc: subprocess.Popen, timeout: float) -> tuple:
    """Ctrl-C ``proc`` as a terminal would and wait for it to exit: (stdout, stderr)."""
    proc.send_signal(signal.SIGINT)
    return proc.communicate(timeout=timeout)
