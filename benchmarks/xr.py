"""XR benchmark: the headset page's controller pose -> the arm command, and its point cloud.

- ``pose_to_command``: the right controller of iwer's emulated Quest 3 is moved in the
  page (headless Chromium, the real page, paired, over wss:// on loopback); the page's
  XR frame loop reads it and sends it; pbd takes it in (:class:`XrPoseSource`), the
  teleoperator maps it and the arm is commanded (``Teleoperator.feed`` + ``step``,
  which calls ``arm.track``). ``end_to_end`` runs from just before the DevTools call
  that sets the pose (so it includes that call) to the arm command; ``pbd_share`` from
  the message's arrival at the server to the arm command. The consumer waits on the
  stream (as a live session's paced loop may not: it polls once per 10 ms tick).
  The peer, in the same run: the same poses sent by a plain WebSocket client to the
  same server (``peer_end_to_end``: send -> arm command).
- ``point_cloud``: a 640x480 depth frame of the simulated camera, turned into the
  page's cloud (every 4th pixel both ways, world frame) and published as fast as the
  server sends it; frames/s the page takes in and applies, and bytes per frame.

The browser runs at the lowest CPU priority (``--browser-niceness``, default 19): the
headset it emulates renders on its own processor.

Bars (DESIGN.md): pbd's share p99 <= 2 ms; end to end median <= one frame of the
page's loop and p99 <= two; point cloud >= 15 frames/s.

    python benchmarks/xr.py --json

prints one JSON object and writes it to benchmarks/results/xr.json. Needs
/usr/bin/chromium and the npm packages (``npm ci``).
"""

from __future__ import annotations

import argparse
import json
import ssl
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from examples_copy import copy_examples_to  # noqa: E402
from view.xr_browser import XrBrowser  # noqa: E402
from websockets.sync.client import connect  # noqa: E402

from pbd.auth import SessionSecret  # noqa: E402
from pbd.bt.engine import load_cell  # noqa: E402
from pbd.cell.registry import open_cell  # noqa: E402
from pbd.cli.xr import cell_twin  # noqa: E402
from pbd.control.realtime import single_threaded_blas  # noqa: E402
from pbd.teach.sources import stream_message, tls_context  # noqa: E402
from pbd.teach.teleop import Teleoperator  # noqa: E402
from pbd.teach.xr_input import XrPoseSource, unregistered  # noqa: E402
from pbd.view.xr_certificate import ensure_certificate  # noqa: E402

CELL = ROOT / "examples" / "cells" / "sim_panda.json"
DT = 0.01
BROWSER_NICENESS = 19
"""The emulated headset runs at the lowest CPU priority: a headset renders on its own
processor, and Chromium rendering the twin in software on the same two cores otherwise
takes them from pbd's threads (pbd's share p99 4.7 ms beside it at equal priority, 1.6 ms
for a plain client: the wake-up of a thread that had no core)."""


def _ms(values_s) -> dict:
    v = np.asarray(values_s, dtype=np.float64) * 1e3
    return {
        "median_ms": round(float(np.median(v)), 3),
        "p99_ms": round(float(np.percentile(v, 99)), 3),
        "max_ms": round(float(v.max()), 3),
        "n": len(v),
    }


class Commanded:
    """The consumer: waits for each message, feeds the teleoperator, commands the arm;
    records (arrival, command) times with the x the controller had."""

    def __init__(self, cell, source: XrPoseSource) -> None:
        self.cell, self.source = cell, source
        self.tel = Teleoperator(cell.arm, world_T_input=unregistered(cell.table))
        self.arrivals: dict[int, float] = {}
        self.commands: list[tuple[float, float, float]] = []  # (x, arrival, command)
        self._handled = 0
        self._stop = threading.Event()
        put = source.inbox.put

        def timed(data: bytes, sender: str) -> None:
            self.arrivals[source.inbox.stats.received + 1] = time.perf_counter()
            put(data, sender)

        source.server.on_message = timed
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        with single_threaded_blas():
            while not self._stop.is_set():
                if not self.source.inbox.wait_handled(self._handled + 1, 0.05):
                    continue
                self._handled = self.source.inbox.stats.received
                arrival = self.arrivals.get(self._handled, time.perf_counter())
                sample = self.source.read()
                if sample is None:
                    continue
                now = self.cell.clock.now()
                self.tel.feed(sample, now)
                self.tel.step(now, DT)  # arm.track: the command
                commanded = time.perf_counter()
                self.cell.clock.wait(DT)
                self.commands.append((float(sample.pose[0, 3]), arrival, commanded))

    def command_for(self, x: float, after: float, timeout: float = 30.0) -> tuple[float, float]:
        """(arrival, command) of the first sample at controller x = ``x`` after ``after``."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for cx, arrival, commanded in reversed(self.commands):
                if abs(cx - x) < 1e-5 and commanded > after:
                    return arrival, commanded
            time.sleep(0.0005)
        raise RuntimeError(f"no command for controller x={x}")

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)


def pose_latency(tmp: Path, n: int, niceness: int) -> dict:
    cell_file, objects, _ = load_cell(CELL)
    cell = open_cell(cell_file, objects, CELL.parent)
    secret = SessionSecret.generate()
    cert, key = tmp / "cert.pem", tmp / "key.pem"
    ensure_certificate(cert, key, ["127.0.0.1"])
    tls = tls_context(cert, key)
    source = XrPoseSource(cell_twin(cell, CELL, cell_file, objects), ssl_context=tls,
                          secret=secret)  # fmt: skip
    consumer = Commanded(cell, source)
    url = f"https://127.0.0.1:{source.address[1]}/?token={secret.token}"
    browser = XrBrowser(tmp / "profile", url, niceness=niceness)
    rng = np.random.default_rng(7)
    e2e, share, peer_e2e, peer_share = [], [], [], []
    try:
        mode = browser.enter()
        browser.controller((0.0, 1.2, -0.3), squeeze=1)
        time.sleep(0.5)
        f0, t0 = browser.eval("window.pbdXr.frames"), time.perf_counter()
        time.sleep(1.0)
        fps = (browser.eval("window.pbdXr.frames") - f0) / (time.perf_counter() - t0)
        grip_x0 = consumer.commands[-1][0]  # the grip pose the page sends: ray + grip offset
        for i in range(n):
            x = round(0.0005 * (1 + i % 40), 6)  # 0.5-20 mm, small steps (no jump rejection)
            time.sleep(float(rng.uniform(0.0, 1.0 / fps)))  # any phase of the page's frame
            start = time.perf_counter()
            browser.controller((x, 1.2, -0.3))
            arrival, commanded = consumer.command_for(grip_x0 + x, start)
            e2e.append(commanded - start)
            share.append(commanded - arrival)
        browser.controller((0.0, 1.2, -0.3), squeeze=0)
    finally:
        browser.close()
    try:  # the peer: a plain WebSocket client, same server, same poses
        client_tls = ssl.create_default_context(cafile=str(cert))
        client_tls.check_hostname = False
        ws_url = f"wss://127.0.0.1:{source.address[1]}/stream?token={secret.token}"
        with connect(ws_url, ssl=client_tls, open_timeout=30, max_size=None) as ws:
            pose = np.eye(4)
            for i in range(n):
                pose[0, 3] = round(0.0005 * (i % 40) + 1e-4, 6)
                time.sleep(float(rng.uniform(0.0, 0.017)))
                start = time.perf_counter()
                ws.send(stream_message(pose, True, time.time()))
                arrival, commanded = consumer.command_for(float(pose[0, 3]), start)
                peer_e2e.append(commanded - start)
                peer_share.append(commanded - arrival)
    finally:
        consumer.close()
        source.close()
        cell.close()
    frame_ms = 1000.0 / fps
    return {
        "session": mode,
        "page_frame_ms": round(frame_ms, 2),
        "end_to_end": _ms(e2e),
        "pbd_share": _ms(share),
        "peer_end_to_end": _ms(peer_e2e),
        "peer_pbd_share": _ms(peer_share),
    }


def cloud_rate(tmp: Path, seconds: float) -> dict:
    examples = copy_examples_to(tmp / "examples")
    cell_path = examples / "cells" / "sim_panda.json"
    doc = json.loads(cell_path.read_text())
    doc["camera"]["depth"] = True
    cell_path.write_text(json.dumps(doc))
    cell_file, objects, _ = load_cell(cell_path)
    cell = open_cell(cell_file, objects, cell_path.parent)
    cert, key = tmp / "cert.pem", tmp / "key.pem"
    ensure_certificate(cert, key, ["127.0.0.1"])
    source = XrPoseSource(cell_twin(cell, cell_path, cell_file, objects),
                          ssl_context=tls_context(cert, key))  # fmt: skip
    browser = XrBrowser(tmp / "profile-cloud", f"https://127.0.0.1:{source.address[1]}/")
    try:
        browser.wait("window.pbdXr && window.pbdXr.connected && window.pbdXr.scene")
        frame = cell.camera.capture()
        message = source.twin.cloud_message(frame)
        assert message is not None, "no depth in the frame"
        source.server.publish_cloud(message)
        browser.wait("window.pbdXr.clouds >= 1")
        c0, t0 = browser.eval("window.pbdXr.clouds"), time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            # a new cloud each time, computed from the frame as the session does
            source.server.publish_cloud(source.twin.cloud_message(frame))
            time.sleep(0.001)
        took = time.perf_counter() - t0
        clouds = browser.eval("window.pbdXr.clouds") - c0
        points = browser.eval("window.pbdXr.cloudPoints")
    finally:
        browser.close()
        source.close()
        cell.close()
    return {
        "frames_per_s": round(clouds / took, 1),
        "bytes_per_frame": len(message),
        "points": points,
        "depth": f"{frame.depth.shape[1]}x{frame.depth.shape[0]}",
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--poses", type=int, default=200, help="poses of each sender")
    parser.add_argument("--cloud-seconds", type=float, default=5.0)
    parser.add_argument(
        "--browser-niceness",
        type=int,
        default=BROWSER_NICENESS,
        help="the emulated headset's CPU priority (0: as pbd's)",
    )
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        latency = pose_latency(Path(tmp), args.poses, args.browser_niceness)
        cloud = cloud_rate(Path(tmp), args.cloud_seconds)
    frame = latency["page_frame_ms"]
    bars = {
        "pbd_share_p99_le_2ms": latency["pbd_share"]["p99_ms"] <= 2.0,
        "end_to_end_median_le_one_frame": latency["end_to_end"]["median_ms"] <= frame,
        "end_to_end_p99_le_two_frames": latency["end_to_end"]["p99_ms"] <= 2 * frame,
        "point_cloud_ge_15_fps": cloud["frames_per_s"] >= 15.0,
    }
    result = {
        "browser_niceness": args.browser_niceness,
        "pose_to_command": latency,
        "point_cloud": cloud,
        "bars": bars,
        "meets_bars": all(bars.values()),
    }
    out = ROOT / "benchmarks" / "results" / "xr.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result) if args.json else json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
