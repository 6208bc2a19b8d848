"""The headset page in headless Chromium with an emulated Quest 3 drives a teach session.

Everything the operator does goes through the real path: the page served over HTTPS
by pbd (its self-signed certificate made on first use), the WebXR session opened by
the page (iwer's emulated Quest 3 installed by the test's init script), the
controller's pose and buttons read in the page's XR frame loop and sent over the
paired WebSocket, the teach session reading it like any stream. A page without the
token is refused at connect and moves nothing. Needs /usr/bin/chromium and the npm
packages (``npm ci``, which ``make test`` runs: three and iwer).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from examples_copy import copy_examples_to

from pbd.auth import SessionSecret
from pbd.bt.engine import load_cell
from pbd.cell.registry import open_cell
from pbd.cli.xr import cell_twin
from pbd.teach.pacing import WallClockPace
from pbd.teach.session import TeachSession
from pbd.teach.sources import tls_context
from pbd.teach.xr_input import XrFeedback, XrPoseSource, unregistered
from pbd.view.xr_assets import ModulesMissing, modules_dir
from pbd.view.xr_certificate import certificate_paths, ensure_certificate

from .chromium import CHROMIUM
from .wire import wait_for
from .xr_browser import XrBrowser

REPO = Path(__file__).resolve().parents[2]


def _npm_missing() -> str | None:
    try:
        root = modules_dir()
    except ModulesMissing as exc:
        return str(exc)
    if not (root / "iwer" / "package.json").is_file():
        return (
            f"iwer (the headset emulator) is not installed in {root}: run npm ci (make test does)"
        )
    return None


pytestmark = [
    pytest.mark.skipif(
        not CHROMIUM.exists(), reason="Debian's chromium is not at /usr/bin/chromium"
    ),
    pytest.mark.skipif(_npm_missing() is not None, reason=_npm_missing() or ""),
]


class LiveSession:
    """A teach session on the simulated cell, ticked on a thread at the wall clock's pace."""

    def __init__(self, tmp: Path, secret: SessionSecret | None) -> None:
        examples = copy_examples_to(tmp / "examples")
        cell_path = examples / "cells" / "sim_panda.json"
        cell_file, objects, _ = load_cell(cell_path)
        self.cell = open_cell(cell_file, objects, cell_path.parent)
        token = tmp / "token"
        cert, key = certificate_paths(token)
        ensure_certificate(cert, key, ["127.0.0.1"])
        twin = cell_twin(self.cell, cell_path, cell_file, objects)
        self.source = XrPoseSource(twin, ssl_context=tls_context(cert, key), secret=secret)
        self.session = TeachSession(
            self.cell,
            objects,
            self.source,
            library=examples / "objects" / "trays.json",
            world_T_input=unregistered(self.cell.table),
        )
        self.session.tick_listeners.append(XrFeedback(self.source))
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        pace = WallClockPace(self.session)  # as pbd teach paces a live input
        while not self._stop.is_set():
            self.session.tick()
            pace.wait()

    @property
    def url(self) -> str:
        return f"https://127.0.0.1:{self.source.address[1]}/"

    def kinds(self) -> list[str]:
        return [e.kind for e in list(self.session.events)]

    def wait(self, predicate, what: str, timeout: float = 60.0) -> None:
        if not wait_for(predicate, timeout):
            events = [(e.kind, e.message) for e in list(self.session.events)][-12:]
            raise AssertionError(f"timed out waiting for {what}; events {events}")

    def close(self) -> None:
        self._stop.set()
        self._thread.join(10)
        self.source.close()
        self.cell.close()


@pytest.fixture
def paired(tmp_path: Path) -> Iterator[tuple[LiveSession, SessionSecret]]:
    secret = SessionSecret.generate()
    live = LiveSession(tmp_path, secret)
    yield live, secret
    live.close()


def test_the_controllers_teach_through_the_page(paired, tmp_path: Path) -> None:
    live, secret = paired
    browser = XrBrowser(tmp_path / "profile", f"{live.url}?token={secret.token}")
    try:
        assert browser.enter() == "immersive-ar"
        assert browser.eval("window.pbdXr.states") > 0  # the twin arrives
        start = live.cell.arm.tcp_pose()
        # grip held: the clutch engages where the hand is
        browser.controller((0.2, 1.2, -0.3), squeeze=1)
        live.wait(lambda: "engaged" in live.kinds(), "the clutch")
        # the hand moves 40 mm right (the headset's x is the world's x, unregistered)
        browser.controller((0.24, 1.2, -0.3))
        live.wait(
            lambda: live.cell.arm.tcp_pose()[0, 3] - start[0, 3] > 0.039,
            "the arm to follow the hand",
        )
        moved = live.cell.arm.tcp_pose()[:3, 3] - start[:3, 3]
        assert np.allclose(moved, [0.04, 0.0, 0.0], atol=2e-3)
        # trigger: the next keyframe (the pre-grasp over the tray in view)
        browser.controller((0.24, 1.2, -0.3), trigger=1)
        live.wait(lambda: "pre_grasp" in live.session.keyframes, "the keyframe")
        browser.controller((0.24, 1.2, -0.3), trigger=0)
        # A closes the gripper, B opens it
        width = live.cell.gripper.status().width_m
        browser.controller((0.24, 1.2, -0.3), a_button=1)
        live.wait(lambda: live.cell.gripper.status().width_m < width - 0.01, "the gripper to close")
        browser.controller((0.24, 1.2, -0.3), a_button=0)
        browser.controller((0.24, 1.2, -0.3), b_button=1)
        live.wait(lambda: live.cell.gripper.status().width_m > width - 0.005, "the gripper to open")
        browser.controller((0.24, 1.2, -0.3), b_button=0)
        # the thumbstick opens the menu of what is feasible now; undo is one of them
        browser.controller((0.24, 1.2, -0.3), thumbstick=1)
        items = browser.wait("window.pbdXr.menu.open && window.pbdXr.menu.items")
        labels = [i["label"] for i in items]
        assert "undo pre-grasp" in labels, labels
        browser.controller((0.24, 1.2, -0.3), thumbstick=0)
        index = labels.index("undo pre-grasp")
        browser.eval(f"window.pbdXr.menu.index = {index}")
        browser.controller((0.24, 1.2, -0.3), trigger=1)
        live.wait(lambda: "pre_grasp" not in live.session.keyframes, "the undo")
        browser.controller((0.24, 1.2, -0.3), trigger=0, squeeze=0)
        live.wait(lambda: "paused" in live.kinds(), "the clutch to release")
        assert live.source.stats.unauthenticated == 0
    finally:
        browser.close()


def test_a_page_without_the_token_moves_nothing(paired, tmp_path: Path) -> None:
    live, _ = paired
    browser = XrBrowser(tmp_path / "profile", live.url)
    try:
        browser.wait("window.pbdXr && window.pbdXr.refused")
        assert not browser.eval("window.pbdXr.scene")  # it sees nothing of the cell either
        live.wait(lambda: live.source.stats.unauthenticated >= 1, "the refusal")
        start = live.cell.arm.tcp_pose()
        assert browser.eval("document.getElementById('pair').hidden") is False
        assert browser.eval("document.getElementById('enter').disabled") is True
        time.sleep(0.5)  # not a timed assertion: nothing may arrive however long we wait
        assert live.source.stats.received == live.source.stats.unauthenticated
        assert np.allclose(live.cell.arm.tcp_pose(), start, atol=1e-6)
        assert "engaged" not in live.kinds()
    finally:
        browser.close()


def test_the_shipped_page_does_not_load_the_emulator() -> None:
    texts = [p.read_text() for p in (REPO / "pbd" / "view" / "xr_page").iterdir()]
    assert texts and not any("iwer" in t for t in texts)
