"""The behaviour tree's status as the viewer's panel shows it.

Fed by the engine's events (``Engine.subscribe``); holds the steps running
now, how many step executions succeeded and failed, and the last failure.
Events arrive on the engine's thread and are read by the viewer's refresh,
hence the lock.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Any


@dataclass
class TreeStatus:
    """Run state accumulated from engine events."""

    task: str = ""
    run: str = "idle"
    running: dict[str, str] = field(default_factory=dict)
    """pointer -> label of every step started and not yet ended."""
    successes: int = 0
    failures: int = 0
    retries: int = 0
    last_failure: str = ""
    question: str = ""
    """The open Confirm's question (``label: message``), empty when none is open."""
    placements: list[tuple[str, float]] = field(default_factory=list)
    """(object, perceived placement error in m) of every Place so far."""
    sim_time: float = 0.0
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False, compare=False)
    _version: int = 0

    def __call__(self, event: Any) -> None:
        """Take one ``pbd.bt.context.Event`` (the engine's listener signature)."""
        with self._lock:
            self._version += 1
            self.sim_time = event.time
            kind = event.kind
            if kind == "run_started":
                self.task, self.run = event.label, "running"
            elif kind == "step_started":
                self.running[event.pointer] = event.label
            elif kind == "step_succeeded":
                self.running.pop(event.pointer, None)
                self.successes += 1
            elif kind == "step_failed":
                self.running.pop(event.pointer, None)
                self.question = ""
                self.failures += 1
                self.last_failure = f"{event.pointer} ({event.label}): {event.message}"
            elif kind == "step_interrupted":
                self.running.pop(event.pointer, None)
                self.question = ""
            elif kind == "operator_answered":
                self.question = ""
            elif kind == "operator":
                self.question = f"{event.label}: {event.message}"
            elif kind == "placement":
                self.placements.append((event.data["object"], event.data["error_m"]))
            elif kind == "step_retried":
                self.retries += 1
            elif kind in ("paused", "resumed", "stopped"):
                self.run = {"paused": "paused", "resumed": "running", "stopped": "stopped"}[kind]
            elif kind == "run_finished":
                self.run = event.message or "finished"
                self.running.clear()
                self.question = ""

    @property
    def version(self) -> int:
        """Bumped by every event: the panel redraws only when it changed."""
        return self._version

    def current_step(self) -> str:
        """The innermost running step (the last one started), or ``""``."""
        with self._lock:
            if not self.running:
                return ""
            pointer, label = next(reversed(self.running.items()))
            return f"{label} ({pointer})" if label else pointer

    def markdown(self) -> str:
        """The panel text."""
        current = self.current_step() or "—"
        with self._lock:
            lines = [
                f"**Task** {self.task or '—'} · **run** {self.run} · t = {self.sim_time:.2f} s",
                f"**Current step** {current}",
                f"**Succeeded** {self.successes} · **failed** {self.failures} "
                f"· **retries** {self.retries}",
            ]
            if self.question:
                lines.append(f"**Waiting for the operator** {self.question}")
            if self.last_failure:
                lines.append(f"**Last failure** {self.last_failure}")
            if self.placements:
                rows = "\n".join(f"| {obj} | {err * 1000:.2f} mm |" for obj, err in self.placements)
                lines.append("| placed | error (seen) |\n| --- | --- |\n" + rows)
        return "\n\n".join(lines)
