"""``pbd teach``: teleoperate, capture keyframes, save primitives, record; ``pbd teach replay``.

Exit codes: 0 the session ended (for a scripted input: with nothing refused);
1 invalid cell / library / script files, or a scripted session in which an
action was refused (e.g. a save the frame rules rejected); 2 usage or
environment (missing file, no terminal for the keyboard, a device that
cannot be opened, a cell whose devices fail).
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Annotated

import typer

from pbd.bt.engine import load_cell
from pbd.cell.errors import CellError
from pbd.cell.registry import open_cell, simulates_perturbations
from pbd.cli.common import EXIT_INVALID, EXIT_OK, EXIT_USAGE, fail_usage, warm_kernels
from pbd.cli.output import check_output
from pbd.cli.pairing import session_secret, show_pairing, stream_pairing_url
from pbd.control.realtime import single_threaded_blas
from pbd.devices.errors import DeviceError
from pbd.dsl.validate import FileReport, InvalidFiles, validate_paths
from pbd.dsl.workspace import Workspace
from pbd.files import did_you_mean
from pbd.teach.dry_run import dry_run
from pbd.teach.guidance import ObstacleClearance, viewer_notes
from pbd.teach.keyboard import KeyboardSource
from pbd.teach.pacing import WallClockPace
from pbd.teach.recorder import Recorder, read_recording
from pbd.teach.registration import load_registration, save_registration
from pbd.teach.session import TeachOptions, TeachSession
from pbd.teach.sources import (
    InputError,
    ScriptSource,
    UdpPoseSource,
    WebSocketPoseSource,
    tls_context,
)
from pbd.teach.task_builder import write_task
from pbd.teach.tui import TerminalLoop

teach_app = typer.Typer(
    help="Teach by demonstration: teleoperate the cell, capture keyframes, save primitives.",
    invoke_without_command=True,
    no_args_is_help=False,
)


def _print_invalid(exc: InvalidFiles) -> None:
    for report in exc.reports:
        for d in report.diagnostics:
            if d.severity == "error":
                typer.echo(d.format_text(), err=True)


def load_library(path: Path) -> dict:
    """Object types of a library file (raises InvalidFiles)."""
    ws = Workspace()
    reports = validate_paths([path], workspace=ws)
    if not all(r.valid for r in reports):
        raise InvalidFiles(reports)
    lf = ws.load(path)
    if lf.kind != "objects":
        diag = lf.diag("error", "kind", f"expected an object library, found a {lf.kind} file")
        raise InvalidFiles([FileReport(lf.display, False, [diag])])
    return {name: d.type for name, d in ws.objects_of(lf).items()}


@dataclass(frozen=True)
class NetworkOptions:
    """How networked inputs authenticate (see docs/teach.md, "Who can drive the robot")."""

    token_file: Path | None = None
    tls_cert: Path | None = None
    tls_key: Path | None = None


def _listen_host(spec: str) -> str:
    """The host part of ``udp://HOST:PORT`` / ``ws[s]://HOST:PORT`` (for the pairing decision)."""
    rest = spec.split("://", 1)[1].rstrip("/")
    host = rest.rpartition(":")[0] or "127.0.0.1"
    return host.strip("[]")


def _network_source(spec: str, net: NetworkOptions):
    """A UDP or WebSocket source; paired when it listens beyond loopback or has a token file."""
    secret = session_secret(_listen_host(spec), net.token_file)
    tls = None
    if net.tls_cert is not None:
        try:
            tls = tls_context(net.tls_cert, net.tls_key)  # type: ignore[arg-type]
        except (OSError, ValueError) as exc:  # ssl.SSLError is an OSError
            fail_usage(f"cannot load --tls-cert/--tls-key: {exc}")
    try:
        if spec.startswith("udp://"):
            src = UdpPoseSource.from_url(spec, secret=secret)
        else:
            src = WebSocketPoseSource.from_url(spec, secret=secret, ssl_context=tls)
    except InputError as exc:
        fail_usage(f"--input {spec}: {exc}")
    except OSError as exc:
        fail_usage(f"cannot listen on {spec}: {exc}")
    if secret is not None:
        scheme = spec.split("://", 1)[0]
        host, port = src.address[0], src.address[1]
        show_pairing(secret, f"--input {spec}", stream_pairing_url(scheme, host, port, secret))
    return src, src.close


def _xr_source(spec: str, cell, cell_path: Path, objects: dict, net: NetworkOptions):
    """``--input xr[://HOST:PORT]``: the headset page, paired like every networked input."""
    from pbd.cli import xr
    from pbd.teach.xr_input import XrPoseSource

    files = xr.page_files(f"--input {spec}")
    try:
        host, port = xr.xr_address(spec)
    except InputError as exc:
        fail_usage(f"--input {spec}: {exc}")
    secret = session_secret(host, net.token_file)
    tls = xr.xr_tls(host, net.token_file, net.tls_cert, net.tls_key)
    cell_file, _, _ = load_cell(cell_path)
    twin = xr.cell_twin(cell, cell_path, cell_file, objects)
    try:
        src = XrPoseSource(twin, ssl_context=tls, host=host, port=port, secret=secret, files=files)
    except OSError as exc:
        fail_usage(f"cannot serve the XR page on {host}:{port}: {exc}")
    xr.announce(xr.page_url(host, src.address[1]), secret, "open it on the headset")
    return src, src.close


def _make_source(spec: str, cell, cell_path: Path, objects: dict, net: NetworkOptions, ros2_node):
    """(source, closer, viewer-or-None) for ``--input`` (``ros2_node``: the session's
    ROS 2 node, for ``ros2:NS``)."""
    if net.tls_cert is not None and not spec.startswith(("wss://", "xr")):
        fail_usage("--tls-cert and --tls-key are for --input wss://HOST:PORT or xr")
    if spec == "xr" or spec.startswith("xr://"):
        return _xr_source(spec, cell, cell_path, objects, net)
    if spec == "keyboard":
        if not sys.stdin.isatty():
            fail_usage("--input keyboard needs a terminal (stdin is not a TTY)")
        return KeyboardSource(cell.clock.now), None
    if spec.startswith("script:"):
        path = Path(spec[len("script:") :])
        if not path.is_file():
            fail_usage(f"{path}: no such script file")
        try:
            return ScriptSource.from_file(path, cell.clock.now), None
        except InputError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(EXIT_INVALID) from None
    if spec.startswith(("udp://", "ws://", "wss://")):
        return _network_source(spec, net)
    if spec.startswith("spacemouse:"):
        from pbd.teach.spacemouse import SpaceMouseSource

        node = spec[len("spacemouse:") :]
        try:
            mouse = SpaceMouseSource(node, cell.clock.now)
        except OSError as exc:
            fail_usage(f"cannot open the SpaceMouse at {node}: {exc.strerror or exc}")
        return mouse, mouse.close
    if spec.startswith("ros2:"):
        from pbd.cli.ros2 import handheld_source

        return handheld_source(spec[len("ros2:") :], ros2_node), None
    if spec == "viewer":
        from pbd.cli.view import cell_viewer  # the viewer is optional at import time
        from pbd.teach.viewer_input import ViewerInput

        cell_file, _, _ = load_cell(cell_path)
        secret = session_secret("127.0.0.1", net.token_file)
        viewer = cell_viewer(cell, cell_path, cell_file, secret=secret)
        try:
            viewer.start()
        except OSError as exc:
            fail_usage(f"cannot serve the viewer: {exc}")
        typer.echo(f"viewer: {viewer.url}", err=True)
        if secret is not None:
            show_pairing(secret, "the viewer", viewer.pairing_url)
        return ViewerInput(viewer.teleop), viewer
    fail_usage(
        f"--input {spec!r}: expected keyboard, viewer, xr, xr://HOST:PORT, udp://HOST:PORT, "
        "ws://HOST:PORT, wss://HOST:PORT, spacemouse:/dev/hidrawN, ros2:NAMESPACE or script:FILE"
    )


@teach_app.callback()
def teach(
    ctx: typer.Context,
    cell: Annotated[Path | None, typer.Option("--cell", help="cell file")] = None,
    objects: Annotated[
        Path | None, typer.Option("--objects", help="object library to save into")
    ] = None,
    input_: Annotated[
        str,
        typer.Option(
            "--input",
            help="keyboard | viewer | xr (the headset page, https://127.0.0.1:8443) | "
            "xr://HOST:PORT | udp://HOST:PORT | ws://HOST:PORT | wss://HOST:PORT | "
            "spacemouse:/dev/hidrawN | ros2:NAMESPACE (NS/pose, NS/joy) | script:FILE",
        ),
    ] = "keyboard",
    token_file: Annotated[
        Path | None,
        typer.Option(
            "--token-file",
            help="keep the pairing token here (read if present, else created 0600); "
            "also requires it on loopback",
        ),
    ] = None,
    tls_cert: Annotated[
        Path | None,
        typer.Option(
            "--tls-cert",
            help="PEM certificate for --input wss:// or xr (xr default: a self-signed one "
            "kept beside --token-file)",
        ),
    ] = None,
    tls_key: Annotated[
        Path | None, typer.Option("--tls-key", help="PEM private key for --tls-cert")
    ] = None,
    record: Annotated[Path | None, typer.Option("--record", help="MCAP file to record")] = None,
    record_camera_hz: Annotated[
        float | None,
        typer.Option(
            "--record-camera-hz",
            help="camera frames recorded per second (default: every frame the session "
            "takes, 5 Hz; 0: none)",
        ),
    ] = None,
    task_out: Annotated[
        Path | None, typer.Option("--task-out", help="write the demonstrated task here")
    ] = None,
    dry_run_cell: Annotated[
        Path | None,
        typer.Option(
            "--dry-run-cell",
            help="simulated cell the written task is run on at the end (default: --cell, "
            "when it is simulated)",
        ),
    ] = None,
    no_dry_run: Annotated[
        bool, typer.Option("--no-dry-run", help="write the task without running it")
    ] = False,
    registration: Annotated[
        str | None,
        typer.Option(
            "--registration",
            help="input registration of this cell to use (and to save a new one under)",
        ),
    ] = None,
    haptic: Annotated[
        str | None, typer.Option("--haptic", help="haptic controller URL (feedback)")
    ] = None,
    force: Annotated[float | None, typer.Option("--force", help="grasp force, N")] = None,
    from_scratch: Annotated[
        list[str] | None,
        typer.Option(
            "--from-scratch",
            help="teach this type as if nothing were taught (its grasp and places left out "
            "for the session; saving writes the new ones); repeatable",
        ),
    ] = None,
    demonstration: Annotated[
        str | None, typer.Option("--demonstration", help="id recorded in the provenance")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print a JSON report at the end")] = False,
    ros2: Annotated[
        bool,
        typer.Option(
            "--ros2",
            help="publish joint states, TF (taught frames too), objects and events on ROS 2",
        ),
    ] = False,
) -> None:
    """Teleoperate CELL and teach the objects of LIB (keys: see docs/teach.md)."""
    if ctx.invoked_subcommand is not None:
        return
    if cell is None or objects is None:
        fail_usage("pbd teach needs --cell CELL and --objects LIB")
    for path in (cell, objects):
        if not path.is_file():
            fail_usage(f"{path}: no such file{did_you_mean(path)}")
    if force is not None and force <= 0:
        fail_usage("--force must be positive")
    if record_camera_hz is not None and record_camera_hz < 0:
        fail_usage(
            f"--record-camera-hz must be 0 (no frames) or positive, got {record_camera_hz:g}"
        )
    check_output(record, "--record")
    check_output(task_out, "--task-out")
    if (tls_cert is None) != (tls_key is None):
        fail_usage("--tls-cert and --tls-key go together")
    net = NetworkOptions(token_file, tls_cert, tls_key)
    try:
        cell_file, cell_objects, _ = load_cell(cell)
        library = load_library(objects)
    except InvalidFiles as exc:
        _print_invalid(exc)
        raise typer.Exit(EXIT_INVALID) from None
    for name in sorted(cell_objects.keys() & library.keys()):
        if cell_objects[name] != library[name]:
            typer.echo(
                f"note: {name} is defined by both {cell}'s objects and {objects}, differently: "
                f"the session uses (and saves into) {objects}'s",
                err=True,
            )
    types = {**cell_objects, **library}
    for name in from_scratch or []:
        if name not in types:
            fail_usage(f"--from-scratch {name}: no such type (known: {', '.join(sorted(types))})")
        types[name] = types[name].model_copy(update={"grasp": None, "place_on": {}})
    try:
        sim = open_cell(cell_file, types, cell.parent)
    except (CellError, ValueError, OSError) as exc:
        fail_usage(f"cannot build the cell from {cell}: {exc}")
    closers = [sim.close]
    try:
        warm_kernels()  # before the input opens: a paired sender is served at once
        ros2_node = None
        if ros2 or input_.startswith("ros2:"):
            from pbd.cli.ros2 import teach_node

            ros2_node = teach_node(cell_file, "--ros2" if ros2 else f"--input {input_}")
            closers.insert(0, ros2_node.close)
        source, extra = _make_source(input_, sim, cell, types, net, ros2_node)
        if extra is not None:
            closers.insert(0, extra if callable(extra) else extra.stop)
        world_T_input = None
        if input_ == "xr" or input_.startswith("xr://"):
            from pbd.teach.xr_input import unregistered

            world_T_input = unregistered(sim.table)
        if registration is not None:
            registered = load_registration(cell, registration)
            world_T_input = registered if registered is not None else world_T_input
            if registered is None:
                typer.echo(
                    f"note: {cell.name} has no registration {registration!r} yet: the input is "
                    "unregistered until three points are taken (key g)",
                    err=True,
                )
        demo_id = demonstration or "teach-" + datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
        session = TeachSession(
            sim,
            types,
            source,
            library=objects,
            world_T_input=world_T_input,
            options=TeachOptions(force=force),
            demonstration_id=demo_id,
        )
        reg_name = registration or "controller"
        session.on_registered = lambda reg: save_registration(cell, reg_name, reg)
        if input_ == "xr" or input_.startswith("xr://"):
            from pbd.teach.xr_input import XrFeedback

            session.tick_listeners.append(XrFeedback(source))
        if extra is not None and hasattr(extra, "update"):
            session.tick_listeners.append(lambda s: extra.update())
        interactive = sys.stdin.isatty() and sys.stdout.isatty()
        shows_notes = extra is not None and hasattr(extra, "show_notes")
        # The obstacle distances are for a person watching: built only when one is.
        clearance = (
            ObstacleClearance.of_cell(cell_file, cell.parent, sim.robot)
            if interactive or shows_notes
            else None
        )
        if shows_notes:
            session.tick_listeners.append(viewer_notes(extra, clearance))
        if ros2:
            from pbd.cli.ros2 import start_teach_bridge

            start_teach_bridge(ros2_node, session, cell_file, cell.parent)
        if record is not None:
            recorder = Recorder(
                record,
                metadata={
                    "cell": str(cell.resolve()),
                    "objects": str(objects.resolve()),
                    "input": input_,
                    "demonstration": demo_id,
                },
                files=[cell, objects],
                camera_hz=record_camera_hz,
            )
            recorder.attach(session)
            closers.insert(0, recorder.close)
        if haptic is not None:
            closers.insert(0, _attach_haptics(session, haptic))
        finished = getattr(source, "finished", None)
        done = (lambda: source.finished) if finished is not None else (lambda: False)
        try:
            with single_threaded_blas():
                if interactive:
                    TerminalLoop(session, input_, finished=done, clearance=clearance).run()
                else:
                    _run_headless(session, done)
        except KeyboardInterrupt:
            pass
        except CellError as exc:
            # the simulated devices could not keep up (e.g. a starved machine)
            typer.echo(f"error: the cell failed: {exc}", err=True)
            raise typer.Exit(EXIT_USAGE) from None
        ran = True
        if task_out is not None and session.actions:
            try:
                written = write_task(
                    task_out, task_out.stem, session.actions, objects, session.sightings
                )
            except (ValueError, InvalidFiles) as exc:
                typer.echo(f"error: demonstrated task not written: {exc}", err=True)
                raise typer.Exit(EXIT_INVALID) from None
            typer.echo(f"task written: {task_out}")
            for line in written.added:
                typer.echo(f"  added {line}")
            if not no_dry_run:
                ran = _dry_run(task_out, dry_run_cell, cell, cell_file.backend)
        _summary(session, as_json)
        refused = [e for e in session.events if e.kind == "refused"]
        code = EXIT_INVALID if (refused and finished is not None) or not ran else EXIT_OK
    finally:
        for close in closers:
            close()
    raise typer.Exit(code)


def _dry_run(task: Path, dry_run_cell: Path | None, cell: Path, backend: str) -> bool:
    """Run the written task on the simulated cell and say how it ended; False when it
    failed (the demonstration is not done)."""
    target = dry_run_cell or cell
    if dry_run_cell is None and not simulates_perturbations(backend):
        typer.echo(
            f"dry run skipped: {cell} is a {backend} cell (--dry-run-cell SIM_CELL runs the "
            "task on a simulated one)",
            err=True,
        )
        return True
    typer.echo(f"dry run of {task} on {target} ...", err=True)
    try:
        outcome = dry_run(task, target)
    except (ValueError, InvalidFiles, CellError) as exc:
        typer.echo(f"error: no dry run on {target}: {exc}", err=True)
        return False
    if outcome.success:
        typer.echo(f"dry run: {outcome.message}")
        return True
    typer.echo(
        f"error: the demonstrated task does not run yet ({outcome.message}): the "
        "demonstration is not done; teach again, or edit the task and check it with pbd run",
        err=True,
    )
    return False


def _attach_haptics(session: TeachSession, url: str):
    from pbd.devices.haptic import HapticController
    from pbd.teach.haptics import HapticFeedback

    try:
        controller = HapticController.open(url)
    except (DeviceError, OSError) as exc:
        fail_usage(f"cannot open the haptic controller at {url}: {exc}")
    HapticFeedback(controller).attach(session)
    return controller.close


def _run_headless(session: TeachSession, done) -> None:
    """No terminal: run as fast as the cell computes for scripts, paced for live inputs."""
    pace = None if isinstance(session.source, ScriptSource) else WallClockPace(session)
    while not done():
        session.tick()
        if pace is not None:
            pace.wait()


def _summary(session: TeachSession, as_json: bool) -> None:
    if as_json:
        report = {
            "keyframes": sorted(session.keyframes),
            "missing": session.missing(),
            "actions": [
                {"kind": a.kind, "object": a.instance_id, "target": a.target_id}
                for a in session.actions
            ],
            "events": [
                {"time": round(e.time, 3), "kind": e.kind, "message": e.message}
                for e in session.events
            ],
        }
        stats = session.input_stats()
        if stats is not None:
            report["input"] = stats.counts()
        typer.echo(json.dumps(report, indent=2))
        return
    for e in session.events:
        typer.echo(f"{e.time:8.2f} {e.kind:13s} {e.message}")
    stats = session.input_stats()
    if stats is not None:
        typer.echo(f"input: {stats.summary()}")
    missing = session.missing()
    typer.echo("missing keyframes: " + (", ".join(missing) if missing else "none"))
    unsaved = unsaved_keyframes(session)
    if unsaved:
        why = f"{', '.join(missing)} still missing" if missing else "S was not pressed after them"
        typer.echo(f"nothing saved of the keyframes {', '.join(unsaved)} ({why})", err=True)


def unsaved_keyframes(session: TeachSession) -> list[str]:
    """Keyframes captured after the last save (or ever, without one): lost on quitting."""
    last_save = max((e.time for e in session.events if e.kind == "saved"), default=float("-inf"))
    return sorted(k for k, kf in session.keyframes.items() if kf.stamp > last_save)


@teach_app.command("replay")
def replay(
    file: Annotated[Path, typer.Argument(help="MCAP recording of pbd teach")],
    cell: Annotated[
        Path | None, typer.Option("--cell", help="cell file (default: the recorded one)")
    ] = None,
    summary: Annotated[
        bool, typer.Option("--summary", help="print what the file holds; no viewer")
    ] = False,
    port: Annotated[int, typer.Option("--port", help="viewer port")] = 8080,
    speed: Annotated[float, typer.Option("--speed", help="playback speed factor")] = 1.0,
    once: Annotated[
        bool, typer.Option("--once", help="stop serving when the playback ends")
    ] = False,
) -> None:
    """Re-run a recorded demonstration in the viewer (or --summary it). Exit 1 unreadable."""
    if not file.is_file():
        fail_usage(f"{file}: no such file")
    if speed <= 0:
        fail_usage("--speed must be positive")
    recording = read_recording(file)
    if not recording.messages:
        typer.echo(f"error: {file}: no messages ({recording.error or 'empty'})", err=True)
        raise typer.Exit(EXIT_INVALID)
    if summary:
        info = {
            "file": str(file),
            "complete": recording.complete,
            "duration_s": round(recording.duration(), 3),
            "topics": recording.topics(),
            "metadata": recording.metadata,
            "attachments": sorted(recording.attachments),
        }
        if recording.error:
            info["truncated"] = recording.error
        typer.echo(json.dumps(info, indent=2))
        raise typer.Exit(EXIT_OK)
    cell_path = cell or Path(recording.metadata.get("cell", ""))
    if not cell_path.is_file():
        fail_usage("no cell file: give --cell (the recorded one is not there)")
    try:
        cell_file, objects, _ = load_cell(cell_path)
    except InvalidFiles as exc:
        _print_invalid(exc)
        raise typer.Exit(EXIT_INVALID) from None
    from pbd.cli.view import cell_viewer
    from pbd.teach.replay import replay_in_viewer

    sim = open_cell(cell_file, objects, cell_path.parent)
    viewer = cell_viewer(sim, cell_path, cell_file, port=port)
    try:
        viewer.start()
        typer.echo(f"viewer: {viewer.url} (Ctrl-C to stop)")
        shown = replay_in_viewer(recording, sim, viewer.update, speed=speed)
        typer.echo(f"replayed {shown} frames" + ("" if once else "; Ctrl-C to stop"))
        while not once:
            time.sleep(0.1)
    except KeyboardInterrupt:
        pass
    except OSError as exc:
        fail_usage(f"cannot serve the viewer: {exc}")
    finally:
        viewer.stop()
        sim.close()
    raise typer.Exit(EXIT_OK)


def register(app: typer.Typer) -> None:
    app.add_typer(teach_app, name="teach")
