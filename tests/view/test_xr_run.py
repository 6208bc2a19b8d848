"""``pbd run --xr``: the headset page watching a run gets the objects where the scene memory
believes them, the running steps' targets, the planned path of each trajectory and the
camera's points, over the page's own socket (a plain WebSocket client here: what the page
draws from them is the browser tests')."""

from __future__ import annotations

import json
import ssl
import threading
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from pbd.bt.engine import Engine
from pbd.cli import app
from pbd.cli.xr import HeadsetView, page_files
from pbd.view.xr_assets import MODULES_ENV, ModulesMissing, modules_dir
from pbd.view.xr_twin import CLOUD_MAGIC

from .conftest import CELL, TASK


def _three_missing() -> str | None:
    try:
        modules_dir()
    except ModulesMissing as exc:
        return str(exc)
    return None


class Page:
    """What a page connected to the headset server receives, collected on a thread."""

    def __init__(self, port: int) -> None:
        insecure = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
        insecure.check_hostname, insecure.verify_mode = False, ssl.CERT_NONE
        self.socket = connect(f"wss://127.0.0.1:{port}/stream", ssl=insecure, open_timeout=10)
        self.states: list[dict] = []
        self.clouds = 0
        self.scene = json.loads(self.socket.recv(timeout=10))
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        try:
            for message in self.socket:
                if isinstance(message, bytes):
                    self.clouds += message.startswith(CLOUD_MAGIC)
                else:
                    self.states.append(json.loads(message))
        except ConnectionClosed:
            pass

    def close(self) -> None:
        self.socket.close()
        self._thread.join(5)


@pytest.mark.skipif(_three_missing() is not None, reason=_three_missing() or "")
def test_a_watched_run_shows_its_targets_path_objects_and_points(
    examples: Path, tmp_path: Path, monkeypatch
) -> None:
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))  # the kept certificate
    cell = examples / CELL
    doc = json.loads(cell.read_text(encoding="utf-8"))
    doc["camera"]["depth"] = True
    cell.write_text(json.dumps(doc), encoding="utf-8")
    engine = Engine.load(examples / TASK, cell, auto_confirm=True)
    headset = HeadsetView.start(engine.cell, cell, engine.cell_file, engine.ctx.objects,
                                page_files("--xr"), "127.0.0.1", 0, None, None, None)  # fmt: skip
    headset.watch(engine)
    page = Page(headset.server.port)
    try:
        while not engine.finished:
            engine.tick()
            headset.publish()  # every tick here: the run is not paced to the wall clock
        headset.publish()
        report = engine.report()
    finally:
        page.close()
        headset.close()
        engine.close()
    assert report.success, report.failure
    assert page.scene["type"] == "scene" and page.states
    grasping = [s for s in page.states if "grasp" in s["targets"]]
    assert grasping, "no state showed a Grasp's targets"
    moving = [s for s in page.states if len(s["path"]) > 2]
    assert moving, "no state showed a planned path"
    ends = {tuple(np.round(s["path"][-1], 3)) for s in moving}
    assert len(ends) > 5  # a path per motion, not one left over
    last = page.states[-1]
    instances = {i.tag_id for i in engine.cell_file.scene.instances}
    assert len(last["objects"]) == len(instances)  # the memory's belief of every tray
    assert page.clouds >= 1  # the camera's depth, as points


def test_run_xr_without_the_npm_packages_says_which_command_installs_them(
    examples: Path, tmp_path: Path, monkeypatch
) -> None:
    monkeypatch.setenv(MODULES_ENV, str(tmp_path / "empty"))
    result = CliRunner().invoke(app, ["run", str(examples / TASK), "--cell",
                                      str(examples / CELL), "--xr"])  # fmt: skip
    assert result.exit_code == 2, result.output
    assert "make xr" in result.output and "Traceback" not in result.output
