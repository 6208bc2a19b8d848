"""Headless Chromium with Meta's headset emulator (iwer, a Quest 3) installed into the page.

The emulator is the test's, not the page's: an init script the test injects
(DevTools ``Page.addScriptToEvaluateOnNewDocument``) imports iwer from the page's
server once the document is parsed (after the page's import map) and installs its
runtime over Chromium's own ``navigator.xr``; the page only reads ``navigator.xr``
when Enter is pressed. The shipped page never loads it. The self-signed
certificate is accepted with ``--ignore-certificate-errors`` (loopback only).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from .chromium import Chromium

EMULATOR = """
if (location.protocol === 'https:') {
  window.__xrDevice = new Promise((resolve) => {
    document.addEventListener('DOMContentLoaded', async () => {
      const iwer = await import('/modules/iwer/build/iwer.module.js');
      const device = new iwer.XRDevice(iwer.metaQuest3);
      device.installRuntime({forceInstall: true});
      window.__xrDevice = device;
      resolve(device);
    });
  });
}
"""


class XrBrowser:
    """A page of the XR server in headless Chromium, with an emulated Quest 3."""

    def __init__(self, profile: Path, url: str, niceness: int = 0) -> None:
        self.chromium = Chromium(
            profile, "about:blank", flags=("--ignore-certificate-errors",), niceness=niceness
        )
        self.chromium.call("Page.enable")
        self.chromium.call("Page.addScriptToEvaluateOnNewDocument", source=EMULATOR)
        self.chromium.call("Page.navigate", url=url)

    def eval(self, expression: str) -> Any:
        """The value of a JavaScript expression in the page (awaited when a promise)."""
        reply = self.chromium.call(
            "Runtime.evaluate",
            expression=expression,
            returnByValue=True,
            awaitPromise=True,
            userGesture=True,
        )
        if "exceptionDetails" in reply:
            raise RuntimeError(f"{expression}: {reply['exceptionDetails']}")
        return reply["result"].get("value")

    def wait(self, expression: str, timeout: float = 60.0) -> Any:
        """Poll until ``expression`` is truthy (generous timeouts, never a fixed sleep)."""
        deadline = time.monotonic() + timeout
        while True:
            value = self.eval(expression)
            if value:
                return value
            if time.monotonic() > deadline:
                state = self.eval("JSON.stringify(window.pbdXr ?? null)")
                raise AssertionError(f"timed out waiting for {expression}; page state {state}")
            time.sleep(0.05)

    def enter(self) -> str:
        """Press Enter XR once the emulator and the stream are up; the session's mode."""
        self.wait("window.__xrDevice && window.__xrDevice.controllers !== undefined")
        self.wait("window.pbdXr && window.pbdXr.connected && window.pbdXr.scene")
        self.eval("document.getElementById('enter').click()")
        return self.wait("window.pbdXr.session")

    def controller(self, position: tuple[float, float, float], **buttons: float) -> None:
        """Put the right controller's target ray at ``position`` (the headset's frame) and
        set its buttons' values (``squeeze``, ``trigger``, ``a_button`` ...)."""
        calls = [f"c.position.set({', '.join(map(str, position))});"]
        for name, value in buttons.items():
            calls.append(f"c.updateButtonValue({json.dumps(name.replace('_', '-'))}, {value});")
        self.eval(
            f"(() => {{ const c = window.__xrDevice.controllers.right; {''.join(calls)} }})()"
        )

    def frames_after(self, count: int = 3) -> None:
        """Wait until the page's XR loop has run ``count`` more frames (the pose went out)."""
        start = self.eval("window.pbdXr.sent")
        self.wait(f"window.pbdXr.sent >= {start + count}")

    def close(self) -> None:
        self.chromium.close()
