"""A terminal driven like a person would: a private tmux server, its keys and its screen.

Shared by the tests of interactive commands (``pbd teach``, ``pbd run``'s operator keys).
"""

from __future__ import annotations

import subprocess
import time
import uuid


class Tmux:
    """One private tmux server (its own socket) running one command."""

    def __init__(self, command: str, cwd) -> None:
        self.socket = f"pbd-test-{uuid.uuid4().hex[:8]}"
        self._run("new-session", "-d", "-s", "t", "-x", "130", "-y", "40", "-c", str(cwd), command)

    def _run(self, *args: str) -> str:
        out = subprocess.run(
            ["tmux", "-L", self.socket, *args], capture_output=True, text=True, timeout=10
        )
        return out.stdout

    def keys(self, *keys: str) -> None:
        for key in keys:
            self._run("send-keys", "-t", "t", "-l", key)
            time.sleep(0.05)

    def screen(self) -> str:
        return self._run("capture-pane", "-p", "-t", "t")

    def wait_for(self, text: str, timeout: float = 45.0) -> str:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            screen = self.screen()
            if text in screen:
                return screen
            time.sleep(0.1)
        raise AssertionError(f"{text!r} never appeared; screen:\n{self.screen()}")

    def alive(self) -> bool:
        return "t" in self._run("list-sessions", "-F", "#{session_name}").split()

    def close(self) -> None:
        self._run("kill-server")
