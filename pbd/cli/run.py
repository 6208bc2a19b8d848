"""``pbd run``, ``pbd compile``: run a task on a cell; show the tree a task compiles to."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Annotated

import typer

from pbd.bt.context import Event
from pbd.bt.engine import Engine, RunReport
from pbd.bt.render import render_tree
from pbd.cell.errors import CellError
from pbd.cli.common import (
    EXIT_INVALID,
    EXIT_OK,
    fail_usage,
    print_invalid,
    stdout_is_terminal,
    warm_perception,
)
from pbd.dsl.validate import InvalidFiles, load_task


def _require_file(path: Path) -> None:
    if not path.is_file():
        fail_usage(f"{path}: no such file")


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` via a temporary file and a rename (never half-written)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    with os.fdopen(fd, "w", encoding="utf-8") as handle:
        handle.write(text)
    os.replace(tmp, path)


class LiveView:
    """Progress in the terminal: one line per step event, redrawn in place on a tty."""

    def __init__(self, tty: bool) -> None:
        self.tty = tty
        self.done = 0

    def __call__(self, event: Event) -> None:
        if event.kind == "step_started":
            self._line(
                f"[{event.time:7.2f}s] {event.pointer}  {event.label} ... ({self.done} done)",
                final=False,
            )
        elif event.kind == "step_succeeded":
            self.done += 1
            self._line(f"[{event.time:7.2f}s] ok   {event.pointer}  {event.label}")
        elif event.kind == "step_failed":
            self._line(f"[{event.time:7.2f}s] FAIL {event.pointer}  {event.label}: {event.message}")
        elif event.kind == "step_retried":
            self._line(
                f"[{event.time:7.2f}s] retry {event.pointer}  {event.label}: {event.message}"
            )
        elif event.kind == "placement":
            self._line(
                f"[{event.time:7.2f}s]      placed {event.data['object']}: seen "
                f"{event.data['error_m'] * 1000:.2f} mm from target"
            )

    def _line(self, text: str, final: bool = True) -> None:
        if self.tty:
            typer.echo("\r\033[K" + text, nl=final)
        elif final:
            typer.echo(text)


def summary(report: RunReport) -> str:
    ok = sum(s.status == "success" for s in report.steps)
    lines = [
        f"{'SUCCESS' if report.success else report.status.upper()}: {report.task} on {report.cell}",
        f"  {ok}/{len(report.steps)} step executions succeeded; "
        f"simulated {report.sim_time_s:.1f} s in {report.wall_time_s:.1f} s wall "
        f"({report.sim_time_s / max(report.wall_time_s, 1e-9):.0f}x real time)",
    ]
    if report.placements:
        seen, true = report.worst_placement()
        line = f"  {len(report.placements)} placement(s), worst error {seen * 1000:.2f} mm (seen)"
        if true is not None:
            line += f", {true * 1000:.2f} mm (sim ground truth)"
        lines.append(line)
    if report.failure:
        lines.append(f"  {report.failure}")
    return "\n".join(lines)


def run(
    task: Annotated[Path, typer.Argument(help="task file")],
    cell: Annotated[Path, typer.Option("--cell", help="cell file")],
    realtime: Annotated[
        bool, typer.Option("--realtime", help="pace the sim to the wall clock")
    ] = False,
    report_path: Annotated[
        Path | None, typer.Option("--json", help="write the run report here")
    ] = None,
    yes: Annotated[bool, typer.Option("--yes", help="answer Confirm steps with yes")] = False,
    view: Annotated[
        bool, typer.Option("--view", help="watch it in the browser (implies --realtime)")
    ] = False,
    host: Annotated[str, typer.Option("--host", help="viewer bind address")] = "127.0.0.1",
    port: Annotated[int, typer.Option("--port", help="viewer port (0: any free)")] = 8080,
    ros2: Annotated[
        bool,
        typer.Option("--ros2", help="publish joint states, TF, events and the tree on ROS 2"),
    ] = False,
) -> None:
    """Run a task on a cell. Exit 0 on success, 1 when the task fails or is invalid."""
    _require_file(task)
    _require_file(cell)
    try:
        engine = Engine.load(task, cell, realtime=realtime, auto_confirm=yes)
    except InvalidFiles as exc:
        print_invalid(exc)
        raise typer.Exit(EXIT_INVALID) from None
    except (ValueError, OSError, CellError) as exc:
        fail_usage(f"cannot build the cell from {cell}: {exc}")
    warm_perception()
    live = LiveView(stdout_is_terminal())
    engine.subscribe(live)
    engine.subscribe(
        lambda e: (
            e.kind == "operator"
            and not yes
            and typer.echo(f"operator: {e.message} (run with --yes to confirm automatically)")
        )
    )
    viewer = None
    if view:
        from pbd.cli.view import start_viewer

        engine.realtime = True
        viewer = start_viewer(engine.cell, cell, engine.cell_file, host, port, task=engine.task)
        viewer.attach_engine(engine)
        typer.echo(f"viewer: {viewer.url}")
    bridge = None
    if ros2:
        from pbd.cli.ros2 import start_bridge

        bridge = start_bridge(engine)
    try:
        while not engine.finished:
            engine.tick()
            if viewer is not None:
                viewer.update_if_due()
            if bridge is not None:
                bridge.update()
        report = engine.report()
        interrupted = False
    except KeyboardInterrupt:
        engine.stop()
        report = engine.report()
        interrupted = True
    if viewer is not None:
        from pbd.cli.view import serve_until_interrupted

        typer.echo(summary(report))
        if not interrupted:
            typer.echo(f"run finished; the viewer stays at {viewer.url} until Ctrl-C")
            serve_until_interrupted(viewer)
        viewer.stop()
    if bridge is not None:
        bridge.update()
        bridge.node.close()
    engine.close()
    if viewer is None:
        typer.echo(summary(report))
    if report_path is not None:
        write_atomic(report_path, json.dumps(report.as_json(), indent=2) + "\n")
    raise typer.Exit(EXIT_OK if report.success else EXIT_INVALID)


def compile_task(
    task: Annotated[Path, typer.Argument(help="task file")],
    ascii_: Annotated[bool, typer.Option("--ascii", help="print the tree (default)")] = False,
    dot: Annotated[Path | None, typer.Option("--dot", help="write Graphviz dot here")] = None,
    svg: Annotated[
        Path | None, typer.Option("--svg", help="write an SVG here (needs Graphviz)")
    ] = None,
) -> None:
    """Show the behaviour tree a task compiles to."""
    _require_file(task)
    try:
        resolved, _ = load_task(task)
    except InvalidFiles as exc:
        print_invalid(exc)
        raise typer.Exit(EXIT_INVALID) from None
    from pbd.bt.compiler import Compiler

    root = Compiler(None).compile(resolved)  # display only: no cell is needed
    if ascii_ or (dot is None and svg is None):
        typer.echo(render_tree(root))
    if dot is not None or svg is not None:
        import py_trees

        graph = py_trees.display.dot_tree(root, with_blackboard_variables=False)
        if dot is not None:
            write_atomic(dot, graph.to_string())
        if svg is not None:
            if shutil.which("dot") is None:
                fail_usage("--svg needs Graphviz's 'dot' program on PATH (or use --dot)")
            write_atomic(svg, graph.create_svg().decode("utf-8"))
    raise typer.Exit(EXIT_OK)


def register(app: typer.Typer) -> None:
    app.command()(run)
    app.command("compile")(compile_task)
