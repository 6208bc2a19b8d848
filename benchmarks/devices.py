"""Device benchmark: tactile stream at 1 kHz, haptic call-to-ACK, Robotiq status poll.

Each simulator runs in its own process (``python -m pbd.devices.sim``) on a
real pty, as a device is its own machine; the driver runs here. Each figure
comes with its peer measured in the same run: a bare reader (pyserial
reads, delimiter split, no decoding) on the same stream, and a bare
write-then-read round trip of the same haptic frame.

    python benchmarks/devices.py --json [--seconds 4]

prints one JSON object and writes it to benchmarks/results/devices.json.
"""

from __future__ import annotations

import argparse
import json
import os
import select
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import serial

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pbd.devices.haptic import HapticController, Pattern  # noqa: E402
from pbd.devices.link import open_device  # noqa: E402
from pbd.devices.protocol import MsgType, encode_frame  # noqa: E402
from pbd.devices.robotiq import RobotiqGripper  # noqa: E402
from pbd.devices.tactile import TactileSensor  # noqa: E402


class SimProcess:
    """A simulator process; its firmware counters are read when it stops."""

    def __init__(self, kind: str, *args: str) -> None:
        env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "pbd.devices.sim", kind, "pty", *args],
            stdout=subprocess.PIPE,
            text=True,
            env=env,
        )
        self.url = self.proc.stdout.readline().strip()
        if not self.url:
            raise RuntimeError(f"{kind} simulator did not start")

    def stop(self) -> dict:
        self.proc.terminate()
        out, _ = self.proc.communicate(timeout=10)
        return json.loads(out.strip().splitlines()[-1])


def _dist_ms(values_s) -> dict:
    v = np.asarray(values_s, dtype=np.float64) * 1e3
    return {
        "p50_ms": float(np.percentile(v, 50)),
        "p99_ms": float(np.percentile(v, 99)),
        "max_ms": float(v.max()),
        "n": len(v),
    }


def bench_tactile(seconds: float) -> dict:
    sim = SimProcess("tactile", "--force", "3")
    arrival, end_to_end = [], []

    def on_sample(sample) -> None:
        now = time.monotonic()
        arrival.append(now - sample.host_time)
        end_to_end.append(now - sample.device_time_us * 1e-6)

    sensor = TactileSensor(sim.url, ring_seconds=seconds + 1)
    sensor.add_callback(on_sample)
    sensor.start()
    sensor.wait_sample()
    cpu0, wall0, frames0 = time.process_time(), time.monotonic(), sensor.stats.frames
    first = sensor.latest()
    time.sleep(seconds)
    last = sensor.latest()
    cpu1, wall1, stats = time.process_time(), time.monotonic(), sensor.stats
    sensor.close()  # STOP_STREAM is ACKed after every sample sent before it
    final = sensor.stats
    report = sim.stop()
    frames = stats.frames - frames0
    span_s = (last.device_time_us - first.device_time_us) * 1e-6
    return {
        "rate_hz": (last.seq - first.seq) / span_s,
        "received_per_s": frames / (wall1 - wall0),
        "frames": final.frames,
        "frames_lost": final.drops,
        "silent_losses": report["emitted"] - final.frames - final.drops,
        "device_dropped": report["dropped"],
        "crc_errors": final.crc_errors,
        "framing_errors": final.framing_errors,
        "seconds": wall1 - wall0,
        "arrival_to_callback": _dist_ms(arrival),
        "sample_to_callback": _dist_ms(end_to_end),
        "p50_ms": float(np.percentile(np.asarray(arrival) * 1e3, 50)),
        "p99_ms": float(np.percentile(np.asarray(arrival) * 1e3, 99)),
        "driver_cpu_share": (cpu1 - cpu0) / (wall1 - wall0),
        "reader_thread_cpu_share": stats.reader_cpu_s / (wall1 - wall0),
        "frames_in_window": frames,
    }


def bench_tactile_peer(seconds: float) -> dict:
    """Bare reader: pyserial reads and delimiter counting, no COBS/CRC/calibration."""
    sim = SimProcess("tactile", "--force", "3")
    port = serial.serial_for_url(sim.url, timeout=0)
    port.write(encode_frame(MsgType.START_STREAM, 1, 0, (1000).to_bytes(2, "little")))
    frames = 0
    cpu0, wall0 = time.process_time(), time.monotonic()
    end = wall0 + seconds
    fd = port.fileno()
    while time.monotonic() < end:
        if not select.select([fd], [], [], 0.05)[0]:
            continue
        frames += port.read(65536).count(0) // 2
    cpu1, wall1 = time.process_time(), time.monotonic()
    port.close()
    sim.stop()
    return {"frames_per_s": frames / (wall1 - wall0), "cpu_share": (cpu1 - cpu0) / (wall1 - wall0)}


def bench_haptic(calls: int) -> dict:
    sim = SimProcess("haptic")
    h = HapticController.open(sim.url)
    h.upload_pattern(Pattern(1, [1.0, 0.6, 0.3], step_s=0.01))
    for _ in range(50):
        h.play(1, mask=0b11, intensity=0.5)
    call_to_ack = []
    for i in range(calls):
        t0 = time.perf_counter()
        h.play(1, mask=1 << (i % 8), intensity=0.5)
        call_to_ack.append(time.perf_counter() - t0)
    direction = []
    for i in range(calls // 4):
        t0 = time.perf_counter()
        h.play_direction(1, (np.cos(i), np.sin(i), 0.3), intensity=0.7)
        direction.append(time.perf_counter() - t0)
    acks_before = h.stream_acks
    h.latency = type(h.latency)()
    period, n_stream = 1 / 500, 500
    t_start = time.monotonic()
    for i in range(n_stream):
        h.stream(np.full(len(h.layout), (i % 50) / 50))
        next_t = t_start + (i + 1) * period
        while time.monotonic() < next_t:
            time.sleep(max(0.0, next_t - time.monotonic() - 2e-4))
    t_stream = time.monotonic() - t_start
    deadline = time.monotonic() + 2
    while h.stream_acks - acks_before < n_stream and time.monotonic() < deadline:
        time.sleep(0.01)
    stream_lat = h.latency.values_s()
    h.close()
    report = sim.stop()
    return {
        **_dist_ms(call_to_ack),
        "play_direction": _dist_ms(direction),
        "stream_rate_hz": n_stream / t_stream,
        "stream_acked": h.stream_acks - acks_before,
        "stream_applied_by_device": report["stream_updates"],
        "stream_ack": _dist_ms(stream_lat),
    }


def bench_haptic_peer(calls: int) -> dict:
    """Bare round trip: write a pre-encoded PLAY frame, read raw bytes until the ACK frame."""
    sim = SimProcess("haptic")
    link = open_device(sim.url)
    link.write(encode_frame(MsgType.UPLOAD_PATTERN, 1, 0, Pattern(1, [1.0]).encode()))
    time.sleep(0.05)
    link.read_some(0.05)
    frame = encode_frame(MsgType.PLAY, 2, 0, bytes([1, 1, 0, 0, 0, 128]))
    rtt = []
    for _ in range(calls):
        t0 = time.perf_counter()
        link.write(frame)
        got = b""
        while got.count(0) < 2:
            got += link.read_some(0.5)
        rtt.append(time.perf_counter() - t0)
    link.close()
    sim.stop()
    return _dist_ms(rtt)


def bench_gripper(calls: int) -> dict:
    sim = SimProcess("gripper")
    g = RobotiqGripper.open(sim.url)
    polls = []
    for _ in range(calls):
        t0 = time.perf_counter()
        g.status()
        polls.append(time.perf_counter() - t0)
    g.close()
    sim.stop()
    return {"status_poll": _dist_ms(polls)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--seconds", type=float, default=4.0, help="tactile stream length")
    parser.add_argument("--calls", type=int, default=2000, help="haptic commands")
    args = parser.parse_args()
    tactile = bench_tactile(args.seconds)
    tactile_peer = bench_tactile_peer(min(args.seconds, 2.0))
    haptic = bench_haptic(args.calls)
    haptic_peer = bench_haptic_peer(args.calls)
    result = {
        "benchmark": "devices",
        "transport": "pty, simulator in its own process",
        "tactile": tactile,
        "tactile_peer_bare_reader": tactile_peer,
        "haptic": haptic,
        "haptic_peer_bare_round_trip": haptic_peer,
        "haptic_vs_peer_p50_ratio": haptic["p50_ms"] / haptic_peer["p50_ms"],
        "gripper": bench_gripper(300),
        "bars": {
            "tactile_1khz_sustained": min(tactile["rate_hz"], tactile["received_per_s"]) > 995.0,
            "tactile_zero_silent_losses": tactile["silent_losses"] == 0,
            "haptic_p99_le_2ms": haptic["p99_ms"] <= 2.0,
        },
        "machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0]},
    }
    out = ROOT / "benchmarks" / "results" / "devices.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1) + "\n")
    if args.json:
        print(json.dumps(result))
        return
    t, h = tactile, haptic
    print(
        f"tactile: {t['rate_hz']:.1f} Hz, lost {t['frames_lost']} (silent "
        f"{t['silent_losses']}), crc {t['crc_errors']}, arrival->callback p50 "
        f"{t['p50_ms']:.3f} ms p99 {t['p99_ms']:.3f} ms, cpu {t['driver_cpu_share']:.1%}"
    )
    print(
        f"haptic: call->ack p50 {h['p50_ms']:.3f} ms p99 {h['p99_ms']:.3f} ms "
        f"(bare peer p50 {haptic_peer['p50_ms']:.3f} ms p99 {haptic_peer['p99_ms']:.3f} ms)"
    )


if __name__ == "__main__":
    main()
