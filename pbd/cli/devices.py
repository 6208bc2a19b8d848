"""``pbd devices list|monitor|simulate``: find, watch and emulate devices."""

from __future__ import annotations

import json
import threading
import time

import typer

from pbd.cli.common import EXIT_INVALID, fail_usage
from pbd.devices.errors import DeviceDisconnected, DeviceError
from pbd.devices.haptic import HapticController
from pbd.devices.ports import list_serial_ports
from pbd.devices.robotiq import MODELS, RobotiqGripper
from pbd.devices.sim.runner import KINDS, make_simulator, run_simulator
from pbd.devices.tactile import TactileSensor

devices_app = typer.Typer(
    help="Serial devices: list ports, monitor a device, run a simulator.", no_args_is_help=True
)


@devices_app.command("list")
def list_cmd(
    as_json: bool = typer.Option(False, "--json", help="Machine-readable output."),
) -> None:
    """Serial ports with their USB serial numbers."""
    ports = list_serial_ports()
    if as_json:
        typer.echo(json.dumps([p.as_dict() for p in ports], indent=1))
        return
    if not ports:
        typer.echo("no serial ports found")
        return
    for p in ports:
        usb = f"{p.vid:04x}:{p.pid:04x} serial={p.serial_number or '-'}" if p.vid else "-"
        typer.echo(f"{p.device:20s} {usb:36s} {p.description}")


@devices_app.command("monitor")
def monitor_cmd(
    url: str = typer.Argument(..., help="/dev/ttyACM0, socket://127.0.0.1:PORT, a pty path"),
    kind: str = typer.Option("tactile", help="tactile, haptic or gripper"),
    seconds: float = typer.Option(0.0, help="Stop after this long (0: until Ctrl-C)."),
    interval: float = typer.Option(0.5, help="Seconds between report lines."),
    model: str = typer.Option("2F-85", help="Robotiq model (gripper only)."),
    as_json: bool = typer.Option(False, "--json", help="One JSON summary at the end."),
) -> None:
    """Live rate, drops, CRC errors and pressures (or latency / gripper status)."""
    if kind not in KINDS:
        fail_usage(f"--kind must be one of {', '.join(KINDS)}, not {kind!r}")
    if interval <= 0 or seconds < 0:
        fail_usage("--interval must be > 0 and --seconds ≥ 0")
    if kind == "gripper" and model not in MODELS:
        fail_usage(f"unknown gripper model {model!r}; known: {', '.join(sorted(MODELS))}")
    monitors = {"tactile": _monitor_tactile, "haptic": _monitor_haptic, "gripper": _monitor_gripper}
    try:
        summary = monitors[kind](url, seconds, interval, model, not as_json)
    except DeviceDisconnected as exc:
        fail_usage(str(exc))
    except DeviceError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(EXIT_INVALID) from None
    if as_json:
        typer.echo(json.dumps(summary))


def _ticks(seconds: float, interval: float):
    end = time.monotonic() + seconds if seconds else None
    try:
        while end is None or time.monotonic() < end:
            time.sleep(interval if end is None else max(0.0, min(interval, end - time.monotonic())))
            yield
    except KeyboardInterrupt:
        return


def _monitor_tactile(url, seconds, interval, _model, live) -> dict:
    with TactileSensor.open(url) as sensor:
        info = sensor.info
        if live:
            typer.echo(
                f"{info.model} serial {info.serial} firmware {info.firmware} "
                f"transducer {info.transducer_serial}, {info.channels} taxels"
            )
        for _ in _ticks(seconds, interval):
            w, st = sensor.window(interval), sensor.stats
            if live:
                typer.echo(
                    f"{w.rate_hz:7.1f} Hz  frames {st.frames:7d}  drops {st.drops:4d}  "
                    f"crc {st.crc_errors:3d}  resyncs {st.resyncs:3d}  {sensor.state.value:8s}"
                    f"  peak {w.peak_pa / 1e3:8.2f} kPa  force {w.mean_force_n:7.2f} N"
                )
        st = sensor.stats
        return {
            "kind": "tactile",
            "info": _info_dict(info),
            "state": sensor.state.value,
            "frames": st.frames,
            "drops": st.drops,
            "crc_errors": st.crc_errors,
            "framing_errors": st.framing_errors,
            "resyncs": st.resyncs,
            "reconnects": st.reconnects,
            "stalls": st.stalls,
        }


def _monitor_haptic(url, seconds, interval, _model, live) -> dict:
    with HapticController.open(url) as haptic:
        info = haptic.info
        if live:
            typer.echo(
                f"{info.model} serial {info.serial} firmware {info.firmware}, "
                f"{len(haptic.layout)} actuators"
            )
        for _ in _ticks(seconds, interval):
            ack = haptic.stop(mask=0)
            if live:
                typer.echo(
                    f"ack in {ack.latency_s * 1e3:6.3f} ms  p99 "
                    f"{haptic.latency.percentile_ms(99):6.3f} ms  state "
                    f"{haptic.state.value}"
                )
        return {
            "kind": "haptic",
            "info": _info_dict(info),
            "ack_p50_ms": haptic.latency.percentile_ms(50),
            "ack_p99_ms": haptic.latency.percentile_ms(99),
            "acks": haptic.latency.count,
        }


def _monitor_gripper(url, seconds, interval, model, live) -> dict:
    with RobotiqGripper.open(url, model) as gripper:
        status = gripper.status()
        for _ in _ticks(seconds, interval):
            status = gripper.status()
            if live:
                typer.echo(
                    f"width {status.width_m * 1e3:6.1f} mm  moving {status.moving!s:5s}"
                    f"  object {status.object_detected!s:5s}  force "
                    f"{status.force_n:6.1f} N  fault {status.fault or '-'}"
                )
        return {
            "kind": "gripper",
            "model": model,
            "width_m": status.width_m,
            "object_detected": status.object_detected,
            "fault": status.fault,
            "modbus": vars(gripper.modbus.stats),
        }


def _info_dict(info) -> dict:
    return {
        "model": info.model,
        "serial": info.serial,
        "firmware": info.firmware,
        "transducer_serial": info.transducer_serial,
        "channels": info.channels,
    }


@devices_app.command("simulate")
def simulate_cmd(
    kind: str = typer.Argument(..., help="tactile, haptic or gripper"),
    where: str = typer.Argument("pty", help="pty, or tcp://127.0.0.1:PORT"),
    seconds: float = typer.Option(0.0, help="Stop after this long (0: until Ctrl-C)."),
    force: float = typer.Option(0.0, help="Tactile: contact force in N."),
    force_hz: float = typer.Option(0.0, help="Tactile: vary the force as a sine at this rate."),
    model: str = typer.Option("2F-85", help="Gripper: 2F-85 or 2F-140."),
) -> None:
    """Run a device emulator; prints where it listens and how to watch it."""
    try:
        sim = make_simulator(kind, force_n=force, force_hz=force_hz, model=model)
    except ValueError as exc:
        fail_usage(str(exc))
    stop = threading.Event()
    try:
        run_simulator(
            sim, where, seconds=seconds or None, stop=stop, on_ready=lambda url: _ready(kind, url)
        )
    except KeyboardInterrupt:
        stop.set()
    except (ValueError, OSError) as exc:
        fail_usage(str(exc))


def _ready(kind: str, url: str) -> None:
    """Say where the simulator listens in words, with the command that watches it."""
    typer.echo(f"{kind} simulator listening on {url}")
    typer.echo(f"watch it with: pbd devices monitor {url} --kind {kind}   (Ctrl-C stops)")


def register(app: typer.Typer) -> None:
    """Add ``pbd devices ...`` to the app."""
    app.add_typer(devices_app, name="devices")
