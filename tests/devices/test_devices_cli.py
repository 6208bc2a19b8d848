"""``pbd devices list|monitor|simulate`` on simulators."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from pbd.cli import devices
from pbd.devices.sim.runner import make_simulator
from pbd.devices.tactile import TactileSensor

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def app():
    app = typer.Typer()
    devices.register(app)

    @app.callback()
    def _root() -> None:
        """Test root."""

    return app


def test_list_json(app):
    result = CliRunner().invoke(app, ["devices", "list", "--json"])
    assert result.exit_code == 0
    ports = json.loads(result.output)
    assert isinstance(ports, list)
    assert all({"device", "serial_number", "vid", "pid"} <= p.keys() for p in ports)


@pytest.mark.parametrize("kind", ["tactile", "haptic", "gripper"])
def test_monitor_json_on_a_simulator(app, kind):
    sim = make_simulator(kind, force_n=2.0)
    url = sim.serve("tcp://127.0.0.1:0")
    try:
        result = CliRunner().invoke(
            app, ["devices", "monitor", url, "--kind", kind, "--seconds", "0.3", "--json"]
        )
    finally:
        sim.stop()
    assert result.exit_code == 0, result.output
    summary = json.loads(result.output)
    assert summary["kind"] == kind
    if kind == "tactile":
        assert summary["frames"] > 100 and summary["drops"] == 0
        assert summary["info"]["transducer_serial"] == "TX-000001"


def test_monitor_live_lines(app):
    sim = make_simulator("tactile", force_n=2.0)
    url = sim.serve("pty")
    try:
        result = CliRunner().invoke(
            app, ["devices", "monitor", url, "--seconds", "0.5", "--interval", "0.2"]
        )
    finally:
        sim.stop()
    assert result.exit_code == 0
    lines = result.output.splitlines()
    assert lines[0].startswith("PBD-TAC16") and "Hz" in lines[1] and "kPa" in lines[1]


@pytest.mark.parametrize(
    "args",
    [
        ["devices", "monitor", "/dev/does-not-exist"],
        ["devices", "monitor", "loop://", "--kind", "nope"],
        ["devices", "simulate", "toaster"],
        ["devices", "simulate", "tactile", "tcp://10.1.2.3:5000", "--seconds", "0.1"],
        ["devices", "simulate", "gripper", "pty", "--model", "3F"],
    ],
)
def test_bad_input_is_a_usage_error(app, args):
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2
    assert "error:" in result.output and "Traceback" not in result.output


def test_simulator_as_a_process_serves_the_driver():
    proc = subprocess.Popen(
        [sys.executable, "-m", "pbd.devices.sim", "tactile", "pty", "--force", "1.5"],
        stdout=subprocess.PIPE,
        text=True,
        cwd=ROOT,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
    )
    try:
        url = proc.stdout.readline().strip()
        assert url.startswith("/dev/pts/")
        with TactileSensor(url) as sensor:
            sample = sensor.wait_sample()
            assert sample.pressures_pa.shape == (16,)
    finally:
        proc.terminate()
        assert proc.wait(timeout=5) == 0


def test_simulate_says_where_it_listens_and_the_monitor_it_names_works():
    """The README's two lines: ``pbd devices simulate tactile pty``, then the monitor."""
    from pbd.cli import app as pbd_app

    script = Path(sys.executable).with_name("pbd")
    proc = subprocess.Popen(
        [str(script), "devices", "simulate", "tactile", "pty", "--seconds", "20"],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        listening = proc.stdout.readline().strip()
        watch = proc.stdout.readline().strip()
        assert listening.startswith("tactile simulator listening on /dev/pts/")
        url = listening.rsplit(" ", 1)[1]
        command = watch.removeprefix("watch it with: ").split("   ")[0]
        assert command == f"pbd devices monitor {url} --kind tactile"
        result = CliRunner().invoke(pbd_app, [*command.split()[1:], "--seconds", "0.3", "--json"])
        assert result.exit_code == 0, result.output
        assert json.loads(result.stdout)["frames"] > 100
    finally:
        proc.terminate()
        proc.wait(timeout=5)
