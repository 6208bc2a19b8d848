"""``pbd view``: the live 3D view of a cell (and a task's taught frames) in a browser."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer

from pbd.bt.engine import load_cell
from pbd.cell.cell_file import static_bodies
from pbd.cell.interfaces import Cell
from pbd.cell.registry import open_cell
from pbd.cli.common import EXIT_INVALID, EXIT_OK, fail_usage, print_invalid
from pbd.cli.pairing import reachable_host, session_secret, show_pairing
from pbd.cli.xr_options import DEFAULT_PORT, TlsCert, TlsKey, XrFlag, XrPort, check_options
from pbd.control.robot import builtin_names, builtin_urdf_path
from pbd.dsl.cell import CellFile
from pbd.dsl.validate import InvalidFiles, load_task
from pbd.dsl.workspace import ResolvedTask
from pbd.view.access import pairing_url
from pbd.view.frame_editor import object_defs
from pbd.view.server import ViewerServer, is_loopback

REFRESH_HZ = 30.0


def cell_urdf(cell: CellFile, cell_dir: Path) -> Path:
    """The URDF a cell's robot is built from (a shipped robot or a path in the cell)."""
    model = cell.robot.model
    if model in builtin_names():
        return builtin_urdf_path(model)
    return (cell_dir / model).resolve()


def cell_viewer(sim: Cell, cell: Path, cell_file: CellFile, **options: Any) -> ViewerServer:
    """A viewer of ``sim`` as every command builds one (not started): the cell's object
    types (their frames editable), its robot's URDF and its static obstacles.

    One place for ``pbd view``, ``pbd run --view`` and ``pbd teach``'s viewers, so none
    of them shows a cell without its obstacles. ``options`` go to :class:`ViewerServer`.
    """
    return ViewerServer(
        sim,
        objects=object_defs(cell),
        urdf=cell_urdf(cell_file, cell.parent),
        obstacles=static_bodies(cell_file, cell.parent),
        **options,
    )


def exposure_warning(host: str) -> str | None:
    """The stderr warning for a bind address other than loopback, else None."""
    if is_loopback(host):
        return None
    return (
        f"warning: binding {host}: anyone who reaches this address can watch the cell; "
        "driving the robot and editing frames need the pairing code below"
    )


def view(
    cell: Annotated[Path, typer.Option("--cell", help="cell file")],
    task: Annotated[
        Path | None, typer.Option("--task", help="task whose taught frames to show")
    ] = None,
    host: Annotated[
        str, typer.Option("--host", help="address to bind (default loopback only)")
    ] = "127.0.0.1",
    port: Annotated[int, typer.Option("--port", help="port (0: any free port)")] = 8080,
    token_file: Annotated[
        Path | None,
        typer.Option(
            "--token-file",
            help="keep the pairing token here (read if present, else created 0600); "
            "also requires it on loopback",
        ),
    ] = None,
    xr: XrFlag = False,
    xr_port: XrPort = DEFAULT_PORT,
    tls_cert: TlsCert = None,
    tls_key: TlsKey = None,
) -> None:
    """Serve a live 3D view of a cell until Ctrl-C. Exit 0 on Ctrl-C, 1 invalid files, 2 usage."""
    for path in (cell, *((task,) if task else ())):
        if not path.is_file():
            fail_usage(f"{path}: no such file")
    check_options(xr, xr_port, tls_cert, tls_key)
    files = None
    if xr:
        from pbd.cli.xr import page_files

        files = page_files("--xr")  # before anything is built: the packages may be missing
    try:
        cell_file, cell_objects, _ = load_cell(cell)
        resolved = load_task(task)[0] if task is not None else None
    except InvalidFiles as exc:
        print_invalid(exc)
        raise typer.Exit(EXIT_INVALID) from None
    objects = dict(cell_objects)
    if resolved is not None:
        objects.update({n: d.type for n, d in resolved.objects.items()})
    try:
        sim = open_cell(cell_file, objects, cell.parent)
    except (ValueError, OSError) as exc:
        fail_usage(f"cannot build the cell from {cell}: {exc}")
    viewer = start_viewer(sim, cell, cell_file, host, port, task=resolved, token_file=token_file)
    headset = None
    if files is not None:
        from pbd.cli.xr import HeadsetView

        headset = HeadsetView.start(sim, cell, cell_file, objects, files, host, xr_port,
                                    token_file, tls_cert, tls_key)  # fmt: skip
    try:
        serve_until_interrupted(
            viewer,
            banner=f"viewer: {viewer.url} (Ctrl-C to stop)",
            on_refresh=headset.publish if headset is not None else None,
        )
    finally:
        if headset is not None:
            headset.close()
        viewer.stop()
        sim.close()
    raise typer.Exit(EXIT_OK)


def start_viewer(
    sim: Cell,
    cell: Path,
    cell_file: CellFile,
    host: str,
    port: int,
    *,
    task: ResolvedTask | None = None,
    token_file: Path | None = None,
) -> ViewerServer:
    """Start a viewer of ``sim``; off loopback (or with a token file) it pairs browsers.

    The warning and the pairing code go to stderr, once.
    """
    if not 0 <= port <= 65535:
        fail_usage(f"--port {port}: expected 0 to 65535")
    warning = exposure_warning(host)
    if warning is not None:
        typer.echo(warning, err=True)
    secret = session_secret(host, token_file)
    viewer = cell_viewer(sim, cell, cell_file, host=host, port=port, task=task, secret=secret)
    try:
        viewer.start()
    except OSError as exc:
        fail_usage(f"cannot serve on {host}:{port}: {exc}")
    if secret is not None:
        name = reachable_host(host)
        page = f"http://{f'[{name}]' if ':' in name else name}:{viewer.port}/"
        show_pairing(secret, "the viewer", pairing_url(page, secret))
    return viewer


def serve_until_interrupted(
    viewer: ViewerServer,
    banner: str | None = None,
    on_refresh: Callable[[], None] | None = None,
) -> None:
    """Keep the view live until Ctrl-C (``on_refresh``: also called at each refresh).

    The banner is printed inside the interrupt guard: a Ctrl-C sent as soon as
    it is read (a script, a quick operator) still ends the view cleanly.
    """
    try:
        if banner is not None:
            typer.echo(banner)
        while True:
            time.sleep(1.0 / REFRESH_HZ)
            viewer.update()
            if on_refresh is not None:
                on_refresh()
    except KeyboardInterrupt:
        pass


def register(app: typer.Typer) -> None:
    app.command()(view)
