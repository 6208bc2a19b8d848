"""Embedding the pbd engine in an application (an HMI or an MES bridge), runnable.

It loads and validates a task and a cell, listens to the run's events, ticks
the engine from its own loop (as a GUI or a bridge does between its other
work), answers the task's Confirm step the way an operator's button would,
pauses the arm for a while when the first Grasp starts and resumes it, and
ends with the run report as JSON. ``docs/embedding.md`` walks through it.

    python examples/embed.py [TASK --cell CELL] [--report report.json]

Exit 0 when the task succeeds, 1 when it fails or the files are invalid.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import pbd

HERE = Path(__file__).resolve().parent
PAUSE_S = 1.0
"""How long the 'operator' keeps the run paused, simulated seconds."""


class Bridge:
    """What an MES bridge keeps: the operator's pending question, what it has seen."""

    def __init__(self) -> None:
        self.question: str | None = None
        self.grasp_started = False

    def on_event(self, event: pbd.Event) -> None:
        """Called by the engine inside ``tick()``: note and forward, never block."""
        if event.kind == "operator":
            self.question = event.message
        if event.kind == "step_started" and event.label.startswith("Grasp"):
            self.grasp_started = True
        if event.kind != "scene":  # scene-memory updates are many; a bridge would filter too
            where = f" {event.pointer}" if event.pointer else ""
            text = f": {event.message}" if event.message else ""
            print(f"{event.time:7.2f}s {event.kind}{where} {event.label}{text}")


def drive(engine: pbd.Engine) -> pbd.RunReport:
    """The application's own loop: tick, answer the operator, pause and resume."""
    bridge = Bridge()
    engine.subscribe(bridge.on_event)
    paused_at: float | None = None
    while not engine.finished:
        engine.tick()  # one tree tick + one tick period of the cell; never blocks
        if bridge.question is not None:
            print(f"         operator asked {bridge.question!r}: answering yes")
            bridge.question = None
            engine.confirm()
        if bridge.grasp_started and paused_at is None:
            engine.pause()  # the arm decelerates and holds; the Grasp will resume in place
            paused_at = engine.cell.clock.now()
        paused_for = engine.cell.clock.now() - paused_at if paused_at is not None else 0.0
        if engine.status == "paused" and paused_for >= PAUSE_S:
            engine.resume()  # the same Grasp continues; finished steps are not redone
    return engine.report()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("task", type=Path, nargs="?", default=HERE / "sort_parts.json")
    parser.add_argument("--cell", type=Path, default=HERE / "cells" / "sim_sorting.json")
    parser.add_argument("--report", type=Path, help="write the run report (JSON) here")
    args = parser.parse_args(argv)

    try:
        engine = pbd.Engine.load(args.task, args.cell)  # validates both files first
    except pbd.InvalidFiles as exc:
        print(exc, file=sys.stderr)  # every error, each with file:line:column and pointer
        return 1

    with engine:  # closing it stops the cell's device simulators (threads, ptys)
        report = drive(engine)
    print(json.dumps(report.as_json(), indent=2))
    if args.report is not None:
        args.report.write_text(json.dumps(report.as_json(), indent=2) + "\n")
    return 0 if report.success else 1


if __name__ == "__main__":
    sys.exit(main())
