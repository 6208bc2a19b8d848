"""A ``pbd`` command started as a terminal starts it: Ctrl-C (SIGINT) interrupts it.

A process started with SIGINT ignored passes that on to every child (POSIX: a
background job of a non-interactive shell ignores SIGINT, and CI launchers and
``nohup`` jobs run so), and Python then installs no KeyboardInterrupt handler: a test
that ends ``pbd view`` or ``pbd teach`` with SIGINT would wait for it forever. Measured:
7 such tests timed out in a suite started from a script's background job, none when the
same suite ran in the foreground. The child restores Python's own handler first.
"""

from __future__ import annotations

import sys

PBD = [
    sys.executable,
    "-c",
    "import signal; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "from pbd.cli import main; main()",
]
"""argv prefix of a ``pbd`` command that Ctrl-C (SIGINT) interrupts, as on a terminal."""
