"""Headless Chromium runs a task from the viewer's run panel: `pbd run --view` waits for
Start, the Confirm is answered with the Yes button, Pause / Resume / Stop take effect.

The clicks are real mouse input (DevTools ``Input.dispatchMouseEvent``) at the
buttons' places on the page; the run's reaction is read both on the page (the
panels' text) and from the command's own output (it prints what the engine
did). Needs Debian's chromium at /usr/bin/chromium.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from interruptible import PBD, reaped

from .chromium import CHROMIUM, Chromium
from .conftest import REPO

pytestmark = pytest.mark.skipif(
    not CHROMIUM.exists(), reason="Debian's chromium is not installed at /usr/bin/chromium"
)

FIND_BUTTON = """(() => {
  const b = [...document.querySelectorAll('button')].find(e => e.innerText.trim() === %s);
  if (!b) return null;
  b.scrollIntoView({block: 'center'});
  const r = b.getBoundingClientRect();
  const off = b.disabled || b.getAttribute('data-disabled') !== null;
  return {x: r.x + r.width / 2, y: r.y + r.height / 2, disabled: off};
})()"""


class Page:
    """The viewer's page in a browser: its text and its buttons."""

    def __init__(self, browser: Chromium) -> None:
        self.browser = browser

    def evaluate(self, expression: str):
        reply = self.browser.call("Runtime.evaluate", expression=expression, returnByValue=True)
        return reply["result"].get("value")

    def text(self) -> str:
        return self.evaluate("document.body.innerText") or ""

    def click(self, label: str, timeout: float = 60.0) -> None:
        """Click ``label`` with the mouse once it is on the page and enabled."""
        deadline = time.monotonic() + timeout
        before = None
        while True:  # enabled, and where it was 0.2 s ago (the panel may still be moving)
            button = self.evaluate(FIND_BUTTON % json.dumps(label))
            if button is not None and not button["disabled"] and button == before:
                break
            if time.monotonic() > deadline:
                raise AssertionError(f"no enabled {label!r} button; page:\n{self.text()}")
            before = button
            time.sleep(0.2)
        x, y = float(button["x"]), float(button["y"])
        mouse = dict(x=x, y=y, button="left", clickCount=1)
        self.browser.call("Input.dispatchMouseEvent", type="mouseMoved", x=x, y=y)
        self.browser.call("Input.dispatchMouseEvent", type="mousePressed", **mouse)
        self.browser.call("Input.dispatchMouseEvent", type="mouseReleased", **mouse)

    def wait_for(self, shown: Callable[[str], bool], what: str, timeout: float = 60.0) -> str:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            text = self.text()
            if shown(text):
                return text
            time.sleep(0.2)
        raise AssertionError(f"the page never showed {what}; page:\n{self.text()}")


class Output:
    """The lines a process prints, collected on a thread."""

    def __init__(self, stream) -> None:
        self.lines: list[str] = []
        self._thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self._thread.start()

    def _read(self, stream) -> None:
        for line in stream:
            self.lines.append(line.rstrip("\n"))

    def wait_for(self, text: str, timeout: float = 60.0) -> str:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for line in list(self.lines):
                if text in line:
                    return line
            time.sleep(0.1)
        raise AssertionError(f"{text!r} never printed; output:\n" + "\n".join(self.lines))


def test_the_run_panel_starts_answers_pauses_and_stops_a_run(examples: Path, tmp_path: Path):
    env = {**os.environ, "PYTHONPATH": str(REPO), "OPENBLAS_NUM_THREADS": "1"}
    cmd = [
        *PBD, "run",
        str(examples / "sort_parts.json"), "--cell", str(examples / "cells/sim_sorting.json"),
        "--view", "--port", "0",
    ]  # fmt: skip
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)  # fmt: skip
    out = Output(proc.stdout)
    with reaped(proc):
        url = out.wait_for("viewer: http://127.0.0.1:").split()[1]
        browser = Chromium(tmp_path / "profile", url)
        try:
            page = Page(browser)
            page.wait_for(lambda t: "press Start" in t, "the run waiting for Start")
            assert not out.lines[-1].startswith("[")  # nothing ran before Start
            page.click("Start")
            page.wait_for(lambda t: "Parts loaded on the table and bins empty?" in t,
                          "the Confirm's question")  # fmt: skip
            page.click("Yes")
            out.wait_for("answered yes (viewer)")
            # the run goes on: it perceives, and the camera panel shows the frame it used
            page.wait_for(lambda t: re.search(r"\d+ tag\(s\)", t) is not None,
                          "the camera's frame", timeout=90)  # fmt: skip
            assert "✔ " in page.text()  # the tree marks finished steps
            page.click("Pause")
            out.wait_for("PAUSED (viewer)")
            text = page.wait_for(lambda t: "run paused" in t, "the paused run")
            done = len([line for line in out.lines if " ok " in line])
            time.sleep(1.0)
            assert len([line for line in out.lines if " ok " in line]) == done  # held
            assert "Resume" in text
            page.click("Resume")
            out.wait_for("resumed (viewer)")
            page.click("Stop")
            out.wait_for("stopped by the operator (viewer)")
            page.wait_for(lambda t: "run stopped" in t, "the stopped run")
        finally:
            browser.close()
        out.wait_for("the viewer stays at")
        proc.send_signal(signal.SIGINT)  # its output is read by ``out``: wait, not communicate
        proc.wait(timeout=30)
    assert proc.returncode == 1, proc.stderr.read()
    assert any(line.startswith("STOPPED: ") for line in out.lines)
