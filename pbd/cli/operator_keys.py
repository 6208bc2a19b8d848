"""The terminal as the operator's input during ``pbd run``: one key per command.

``y`` / ``n`` answer the open Confirm, ``p`` pauses (and resumes when
paused), ``r`` resumes, ``s`` stops, Enter starts a run that waits for a
start (``--view``). The terminal is in cbreak mode while the run lasts (keys
arrive one at a time, not echoed, and do not reach the shell afterwards);
Ctrl-C still interrupts. Reading never blocks: the engine polls every tick.
"""

from __future__ import annotations

import os
import select
import sys
import termios
import tty
from collections.abc import Sequence
from typing import TextIO

from pbd.operator import Command, OperatorRequest, RunState

KEYS_HELP = "y yes · n no · p pause · s stop"
PAUSED_HELP = "p resume · s stop"


class TerminalKeys:
    """Operator input from the keys of the terminal on ``stdin`` (a context manager)."""

    by = "terminal"

    def __init__(self, stdin: TextIO = sys.stdin) -> None:
        self.fd = stdin.fileno()
        self._saved: list | None = None

    def __enter__(self) -> TerminalKeys:
        self._saved = termios.tcgetattr(self.fd)
        tty.setcbreak(self.fd)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._saved is not None:
            termios.tcsetattr(self.fd, termios.TCSADRAIN, self._saved)
            self._saved = None

    def poll(self, state: RunState) -> Sequence[OperatorRequest]:
        requests = []
        for key in self._read():
            command = self.command(key, state.status)
            if command is not None:
                requests.append(OperatorRequest(command, f"terminal key {key.strip() or 'Enter'}"))
        return requests

    @staticmethod
    def command(key: str, status: str) -> Command | None:
        """The command a key means in a run of ``status`` (None: not a key of ours)."""
        key = key.lower()
        if key == "p":
            return Command.RESUME if status == "paused" else Command.PAUSE
        return {
            "y": Command.YES, "n": Command.NO, "r": Command.RESUME, "s": Command.STOP,
            "\r": Command.START, "\n": Command.START,
        }.get(key)  # fmt: skip

    def _read(self) -> str:
        keys = ""
        while select.select([self.fd], [], [], 0)[0]:
            data = os.read(self.fd, 64)
            if not data:  # end of input: nobody is there any more, nothing to read
                break
            keys += data.decode("utf-8", errors="ignore")
        return keys
