"""Flood benchmark: 10 000 bad datagrams a second against an authenticated UDP teach input.

A :class:`TeachSession` on the sim cell reads a paired ``udp://`` source
(HMAC-signed samples from this process, one per tick) and ticks at 100 Hz,
paced to the wall clock. Each tick (input, teleoperation, the cell's control
steps, perception at 5 Hz) is timed, and so is the source's ``read()`` alone.
Three conditions, interleaved in blocks so drift hits them alike:

- ``quiet``: only the paired sender;
- ``peer``: a flood process sends 10 000 datagrams/s at a *different* socket
  nobody reads: the flood sender's own load on the shared machine;
- ``flood``: the same flood at the session's source: unsigned JSON, datagrams
  signed with another secret, tampered ones, replays of a captured genuine
  datagram and random bytes.

The bar: the flood leaves the tick time within 10 % of the quiet case (the
ratio against ``peer``, measured in the same run, takes the machine's share
out). All traffic on loopback.

    python benchmarks/stream_auth.py --json

prints one JSON object and writes it to benchmarks/results/stream_auth.json.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import multiprocessing as mp
import os
import socket
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pbd.auth import MessageSigner, SessionSecret  # noqa: E402
from pbd.bt.engine import load_cell  # noqa: E402
from pbd.cell.registry import open_cell  # noqa: E402
from pbd.control.realtime import single_threaded_blas  # noqa: E402
from pbd.teach.session import TeachSession  # noqa: E402
from pbd.teach.sources import UdpPoseSource, stream_message  # noqa: E402

CELL = ROOT / "examples" / "cells" / "sim_panda.json"
DT = 0.01
RATE = 10_000


def _stats(values_s) -> dict:
    v = np.asarray(values_s, dtype=np.float64) * 1e6
    return {
        "median_us": round(float(np.median(v)), 1),
        "p99_us": round(float(np.percentile(v, 99)), 1),
        "max_us": round(float(v.max()), 1),
        "n": int(v.size),
    }


def _bad_datagrams(captured: bytes) -> list[bytes]:
    """The flood's repertoire: what a machine on the LAN without the secret can send."""
    pose = np.eye(4)
    pose[:3, 3] = (0.02, 0.0, -0.02)
    intruder = MessageSigner(SessionSecret.generate())
    evil = stream_message(pose, True, 1e9, ["close"])
    rng = np.random.default_rng(0)
    return [
        evil,
        stream_message(pose, True, 1e9, ["close"], signer=intruder),
        captured[:44] + evil,
        captured,
        rng.bytes(200),
    ]


def _flood(address: tuple[str, int], captured: bytes, rate: int, stop, sent) -> None:
    """Send ``rate`` datagrams a second at ``address`` (in 1 ms bursts) until ``stop`` is set."""
    repertoire = _bad_datagrams(captured)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    per_ms, n, start = rate / 1000.0, 0, time.perf_counter()
    while not stop.is_set():
        due = int((time.perf_counter() - start) * 1000.0 * per_ms)
        while n < due:
            with contextlib.suppress(OSError):  # a full buffer loses it, as a network would
                tx.sendto(repertoire[n % len(repertoire)], address)
            n += 1
        sent.value = n
        time.sleep(0.001)
    tx.close()


class _TimedControl:
    """``cell.clock.wait`` timed: the cell's control loop steps of one tick period."""

    def __init__(self, clock) -> None:
        self.wait = clock.wait
        self.times: list[float] = []

    def __call__(self, dt: float) -> None:
        t0 = time.perf_counter()
        self.wait(dt)
        self.times.append(time.perf_counter() - t0)


class _TimedSource:
    """The source with its ``read()`` timed (the input's share of the tick)."""

    def __init__(self, source: UdpPoseSource) -> None:
        self.source = source
        self.times: list[float] = []

    @property
    def stats(self):
        return self.source.stats

    def read(self):
        t0 = time.perf_counter()
        sample = self.source.read()
        self.times.append(time.perf_counter() - t0)
        return sample


def _run_block(session, timed, tx, signer, seconds: float, dest) -> list[float]:
    """Tick at 100 Hz of wall time for ``seconds``; one signed sample sent before each tick."""
    ticks: list[float] = []
    start = time.perf_counter()
    for k in range(round(seconds / DT)):
        now = session.cell.clock.now()
        pose = np.eye(4)
        pose[0, 3] = 0.02 * np.sin(now)
        tx.sendto(stream_message(pose, True, now, signer=signer), dest)
        t0 = time.perf_counter()
        session.tick()
        ticks.append(time.perf_counter() - t0)
        lag = start + (k + 1) * DT - time.perf_counter()
        if lag > 0:
            time.sleep(lag)
    return ticks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print the JSON object only")
    parser.add_argument("--block", type=float, default=3.0, help="seconds per block")
    parser.add_argument("--rounds", type=int, default=3, help="blocks per condition")
    parser.add_argument("--rate", type=int, default=RATE, help="bad datagrams per second")
    args = parser.parse_args()
    cell_file, objects, _ = load_cell(CELL)
    cell = open_cell(cell_file, objects, CELL.parent)
    secret = SessionSecret.generate()
    udp = UdpPoseSource("127.0.0.1", 0, secret=secret)
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # the peer's target: never read
    sink.bind(("127.0.0.1", 0))
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    signer = MessageSigner(secret)
    captured = stream_message(np.eye(4), True, 0.0, signer=signer)  # genuine, then replayed
    timed = _TimedSource(udp)
    control = _TimedControl(cell.clock)
    cell.clock.wait = control  # type: ignore[method-assign]
    results: dict[str, dict[str, list]] = {
        c: {"tick": [], "read": [], "control": [], "sent": []} for c in ("quiet", "peer", "flood")
    }
    ctx = mp.get_context("spawn")
    try:
        with single_threaded_blas():
            session = TeachSession(cell, objects, timed)
            _run_block(session, timed, tx, signer, 1.0, udp.address)  # warm-up
            for _ in range(args.rounds):
                for condition in ("quiet", "peer", "flood"):
                    stop, sent = ctx.Event(), ctx.Value("q", 0)
                    proc = None
                    if condition != "quiet":
                        target = udp.address if condition == "flood" else sink.getsockname()
                        flood_args = (target, captured, args.rate, stop, sent)
                        proc = ctx.Process(target=_flood, args=flood_args)
                        proc.start()
                        while sent.value == 0 and proc.is_alive():  # flooding before the block
                            time.sleep(0.05)
                    timed.times.clear()
                    control.times.clear()
                    before, t0 = sent.value, time.perf_counter()
                    ticks = _run_block(session, timed, tx, signer, args.block, udp.address)
                    rate = (sent.value - before) / (time.perf_counter() - t0)
                    results[condition]["tick"] += ticks
                    results[condition]["read"] += list(timed.times)
                    results[condition]["control"] += list(control.times)
                    if proc is not None:
                        stop.set()
                        proc.join(10)
                        results[condition]["sent"].append(rate)
    finally:
        udp.close()
        sink.close()
        tx.close()
        cell.close()

    def ratio(what: str, a: str, b: str) -> float:
        return round(float(np.median(results[a][what]) / np.median(results[b][what])), 3)

    def ratios(what: str) -> dict[str, float]:
        pairs = (("flood", "quiet"), ("flood", "peer"), ("peer", "quiet"))
        return {f"{a}_vs_{b}": ratio(what, a, b) for a, b in pairs}

    stats = udp.stats
    result = {
        "benchmark": "stream_auth",
        "cpu_count": os.cpu_count(),
        "flood_rate_requested_per_s": args.rate,
        "flood_rate_sent_per_s": round(float(np.mean(results["flood"]["sent"])), 0),
        "peer_rate_sent_per_s": round(float(np.mean(results["peer"]["sent"])), 0),
        "control_loop": {c: _stats(results[c]["control"]) for c in results},
        "session_tick": {c: _stats(results[c]["tick"]) for c in results},
        "source_read": {c: _stats(results[c]["read"]) for c in results},
        "ratio_median": {what: ratios(what) for what in ("control", "tick", "read")},
        "bar_ratio": 1.10,
        "source_stats": stats.counts(),
        "genuine_samples_accepted": len(stats.senders) > 0,
        "teleop_mode_at_end": session.teleop.mode,
    }
    out = ROOT / "benchmarks" / "results" / "stream_auth.json"
    out.write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps(result) if args.json else json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
