"""``pbd run``, ``pbd compile``: run a task on a cell; show the tree a task compiles to."""

from __future__ import annotations

import contextlib
import json
import re
import shutil
import sys
import time
from pathlib import Path
from typing import Annotated

import typer

from pbd.bt.compiler import step_title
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
    warm_kernels,
)
from pbd.cli.operator_keys import KEYS_HELP, PAUSED_HELP, TerminalKeys
from pbd.cli.output import check_output, write_output
from pbd.cli.xr_options import DEFAULT_PORT, TlsCert, TlsKey, XrPort, check_options
from pbd.dsl.validate import InvalidFiles, load_task
from pbd.files import did_you_mean
from pbd.operator import Unattended

NOBODY = (
    "standard input is not a terminal; run with --yes to answer yes, "
    "or with --view to answer in the browser"
)


def _require_file(path: Path) -> None:
    if not path.is_file():
        fail_usage(f"{path}: no such file{did_you_mean(path)}")


class LiveView:
    """Progress in the terminal: one line per step event, redrawn in place on a tty.

    Each line starts with the cell's clock and its unit (``sim`` seconds on a simulated
    cell, which runs faster than the wall clock); steps read as label, then pointer. The
    line in place shows the running step, or the open question with the keys that
    answer it, or that the run is paused (``keys``: the operator's keys when the
    terminal is an operator input).
    """

    def __init__(self, tty: bool, simulated: bool = False, keys: bool = False) -> None:
        self.tty = tty
        self.clock = "sim" if simulated else "t"
        self.keys = keys
        self.done = 0
        self.status_line = ""

    def __call__(self, event: Event) -> None:
        at = f"[{self.clock} {event.time:7.2f} s]"
        step = step_title(event.label, event.pointer)
        if event.kind == "step_started":
            self.status_line = f"{at} {step} ... ({self.done} done)"
            self._line(self.status_line, final=False)
        elif event.kind == "operator":
            keys = f"  [{KEYS_HELP}]" if self.keys else ""
            self.status_line = f"{at} {step}  ? {event.message}{keys}"
            self._line(self.status_line, final=not self.tty)
        elif event.kind == "operator_answered":
            self._line(f"{at}      answered {event.message} ({event.data['by']})")
        elif event.kind == "paused":
            keys = f"  [{PAUSED_HELP}]" if self.keys else ""
            self._line(f"{at} PAUSED ({event.message}){keys}", final=not self.tty)
        elif event.kind == "resumed":
            self._line(f"{at} resumed ({event.message})")
            if self.tty and self.status_line:
                self._line(self.status_line, final=False)
        elif event.kind == "step_succeeded":
            self.done += 1
            self._line(f"{at} ok   {step}")
        elif event.kind == "step_failed":
            self._line(f"{at} FAIL {step}: {event.message}")
        elif event.kind == "step_retried":
            self._line(f"{at} retry {step}: {event.message}")
        elif event.kind == "placement":
            self._line(
                f"{at}      placed {event.data['object']}: seen "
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
    if report.placements:
        cycles = ", ".join(f"{o} {t:.1f} s" for o, t in report.cycle_times())
        lines.append(f"  cycle per object: {cycles}")
    shares = report.time_shares()
    active = sum(shares.values())
    if active > 0.0:
        parts = ", ".join(f"{kind} {100 * t / active:.0f} %" for kind, t in shares.items() if t)
        lines.append(f"  steps' time: {parts} (of {active:.1f} s)")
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
        bool,
        typer.Option(
            "--view",
            help="watch and control it in the browser: the run waits for Start there "
            "(implies --realtime)",
        ),
    ] = False,
    host: Annotated[str, typer.Option("--host", help="viewer bind address")] = "127.0.0.1",
    port: Annotated[int, typer.Option("--port", help="viewer port (0: any free)")] = 8080,
    record: Annotated[
        Path | None, typer.Option("--record", help="record the run (rosbag2 MCAP, docs/teach.md)")
    ] = None,
    seed: Annotated[
        int | None, typer.Option("--seed", min=0, help="replay this seed of `pbd certify`")
    ] = None,
    perturb: Annotated[
        str | None, typer.Option("--perturb", help="with --seed: preset or perturbation file")
    ] = None,
    ros2: Annotated[
        bool,
        typer.Option("--ros2", help="publish joint states, TF, events and the tree on ROS 2"),
    ] = False,
    xr: Annotated[
        bool,
        typer.Option(
            "--xr",
            help="watch it in a headset: the page (WebXR, HTTPS) on --host:--xr-port "
            "(implies --realtime)",
        ),
    ] = False,
    xr_port: XrPort = DEFAULT_PORT,
    tls_cert: TlsCert = None,
    tls_key: TlsKey = None,
) -> None:
    """Run a task on a cell.

    On a terminal the keys answer and control the run: y / n answer a Confirm
    step, p pauses (p again resumes), s stops. Without a terminal, --yes or
    --view, a Confirm fails at once (nobody can answer it).

    ``--seed S --perturb SPEC`` replays trial S of ``pbd certify --spec/--preset SPEC``
    exactly (``--seed`` alone: the ``nominal`` preset).

    Exit 0 on success; 1 when the task fails, is invalid, or is stopped (s,
    the viewer's Stop, Ctrl-C); 2 for a usage or environment error.
    """
    _require_file(task)
    _require_file(cell)
    check_output(report_path, "--json")
    check_output(record, "--record")
    if perturb is not None and seed is None:
        fail_usage("--perturb draws trial --seed S: give the seed too")
    check_options(xr, xr_port, tls_cert, tls_key)
    files = None
    if xr:
        from pbd.cli.xr import page_files

        files = page_files("--xr")  # before anything is built: the packages may be missing
    options = {"realtime": realtime or xr, "auto_confirm": yes, "wait_for_start": view}
    try:
        if seed is None:
            engine = Engine.load(task, cell, **options)
        else:
            from pbd.certify.trial import replay_engine

            engine = replay_engine(task, cell, perturb or "nominal", seed, **options)
    except InvalidFiles as exc:
        print_invalid(exc)
        raise typer.Exit(EXIT_INVALID) from None
    except (ValueError, OSError, CellError) as exc:
        fail_usage(f"cannot build the cell from {cell}: {exc}")
    warm_kernels()
    if record is not None:
        from pbd.teach.run_recording import record_run

        record_run(engine, record, files=[task, cell], metadata={"task": str(task.resolve())})
    keys = TerminalKeys() if sys.stdin.isatty() else None
    if keys is not None:
        engine.add_operator(keys)
    elif not (yes or view):
        engine.add_operator(Unattended(NOBODY))
    simulated = engine.cell.truth is not None
    engine.subscribe(LiveView(stdout_is_terminal(), simulated=simulated, keys=keys is not None))
    viewer = None
    if view:
        from pbd.cli.view import start_viewer

        engine.realtime = True
        viewer = start_viewer(engine.cell, cell, engine.cell_file, host, port, task=engine.task)
        viewer.attach_engine(engine)
        typer.echo(f"viewer: {viewer.url}")
        typer.echo("press Start in the viewer" + (" (or Enter here)" if keys else ""))
    headset = None
    if files is not None:
        from pbd.cli.xr import HeadsetView

        headset = HeadsetView.start(engine.cell, cell, engine.cell_file, engine.ctx.objects, files,
                                    host, xr_port, None, tls_cert, tls_key)  # fmt: skip
        headset.watch(engine)
    bridge = None
    if ros2:
        from pbd.cli.ros2 import start_bridge

        bridge = start_bridge(engine, cell.parent)
    try:
        with keys if keys is not None else contextlib.nullcontext():
            while not engine.finished:
                engine.tick()
                if viewer is not None:
                    viewer.update_if_due()
                if bridge is not None:
                    bridge.update()
                if headset is not None:
                    headset.publish_if_due()
                if engine.waiting_for_operator:  # a person's pace: no sim time to hurry
                    time.sleep(engine.tick_period)
        report = engine.report()
        interrupted = False
    except KeyboardInterrupt:
        engine.stop("Ctrl-C")
        report = engine.report()
        interrupted = True
    if viewer is not None:
        from pbd.cli.view import serve_until_interrupted

        typer.echo(summary(report))
        if not interrupted:
            banner = f"run finished; the viewer stays at {viewer.url} until Ctrl-C"
            serve_until_interrupted(viewer, banner=banner)
        viewer.stop()
    if bridge is not None:
        bridge.update()
        bridge.node.close()
    if headset is not None:
        headset.publish()
        headset.close()
    engine.close()
    if viewer is None:
        typer.echo(summary(report))
    if report_path is not None:
        write_output(report_path, json.dumps(report.as_json(), indent=2) + "\n", "the run report")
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
    check_output(dot, "--dot")
    check_output(svg, "--svg")
    if svg is not None and shutil.which("dot") is None:
        fail_usage("--svg needs Graphviz's 'dot' program on PATH (or use --dot)")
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
        graph.set_name(re.sub(r"\W", "_", resolved.task.name))  # py_trees names it "pastafarianism"
        if dot is not None:
            write_output(dot, graph.to_string(), "the Graphviz graph")
        if svg is not None:
            write_output(svg, graph.create_svg(), "the SVG")
    raise typer.Exit(EXIT_OK)


def register(app: typer.Typer) -> None:
    app.command()(run)
    app.command("compile")(compile_task)
