"""ROS 2 benchmark: JointState at 1 kHz through pbd's node, against rclpy→rclpy, and TF cost.

Measured in one run, on loopback (a random domain, the settings of
:mod:`pbd.ros2.loopback`), each pair in processes of its own:

- ``pbd_to_rclpy``: pbd's node (Cyclone DDS) publishes ``sensor_msgs/JointState``
  (9 joints) at ``--rate`` Hz for ``--seconds``; an rclpy node (Fast DDS) receives;
- ``rclpy_to_pbd``: the other way;
- ``rclpy_to_rclpy``: the peer, both ends rclpy on Fast DDS, same QoS (reliable,
  keep last 100) and pacing;
- ``tf_tick``: what :class:`pbd.ros2.run_bridge.RunBridge` spends per tick on
  ``/tf`` with 50 object instances and the Panda's links (build + serialise +
  write), and the same frames' build alone.

Latency is the receiver's wall clock minus the message's stamp (one machine,
one clock). Bars (DESIGN.md): 0 lost; p99 within 1.5x of rclpy→rclpy.

    python benchmarks/ros2.py --json [--seconds 10] [--rate 1000]

prints one JSON object and writes it to benchmarks/results/ros2.json.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pbd import geometry  # noqa: E402
from pbd.control.robot import RobotModel  # noqa: E402
from pbd.ros2 import loopback  # noqa: E402
from pbd.ros2.msgs import Header, JointState, TFMessage, time_of  # noqa: E402
from pbd.ros2.node import Node  # noqa: E402
from pbd.ros2.qos import default  # noqa: E402
from pbd.ros2.run_bridge import WORLD, TfBroadcaster, stamped  # noqa: E402

RCLPY = Path(__file__).with_name("ros2_rclpy.py")
TOPIC = "/bench/joint_states"
NAMES = [f"joint{i}" for i in range(1, 10)]


def stats(latencies: list[float], sent: int) -> dict:
    lat = np.array(latencies) * 1000.0
    return {
        "sent": sent,
        "received": len(latencies),
        "lost": sent - len(latencies),
        "latency_ms": {
            "p50": round(float(np.median(lat)), 4) if lat.size else None,
            "p99": round(float(np.percentile(lat, 99)), 4) if lat.size else None,
            "max": round(float(lat.max()), 4) if lat.size else None,
        },
    }


def start(env: dict, *args: str) -> subprocess.Popen:
    p = subprocess.Popen(
        [sys.executable, str(RCLPY), *args],
        env={**os.environ, **env},
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
    )
    assert p.stdout is not None and p.stdout.readline().strip() == b"ready"
    return p


def result_of(p: subprocess.Popen) -> dict:
    out, _ = p.communicate(timeout=180)
    return json.loads(out.decode().strip().splitlines()[-1])


def rclpy_to_rclpy(env: dict, n: int, rate: float) -> dict:
    sub = start(env, "sub", str(n))
    pub = start(env, "pub", str(n), str(rate))
    got = result_of(sub)
    pub.wait(60)
    return stats(got["latencies"], n)


def pbd_to_rclpy(env: dict, n: int, rate: float) -> dict:
    sub = start(env, "sub", str(n))
    with Node("bench_pbd_pub", env={**os.environ, **env}) as node:
        pub = node.publisher(TOPIC, JointState, default(100))
        time.sleep(3.0)  # discovery and matching
        period, next_t = 1.0 / rate, time.perf_counter()
        for i in range(n):
            pub.publish(
                JointState(Header(time_of(time.time()), ""), NAMES, [float(i)] * 9, [0.0] * 9, [])
            )
            next_t += period
            delay = next_t - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
        got = result_of(sub)
    return stats(got["latencies"], n)


def rclpy_to_pbd(env: dict, n: int, rate: float) -> dict:
    latencies: list[float] = []
    done = threading.Event()

    def on_msg(m: JointState) -> None:
        latencies.append(time.time() - (m.header.stamp.sec + m.header.stamp.nanosec * 1e-9))
        if len(latencies) >= n:
            done.set()

    with Node("bench_pbd_sub", env={**os.environ, **env}) as node:
        node.subscription(TOPIC, JointState, on_msg, default(100))
        pub = start(env, "pub", str(n), str(rate))
        done.wait(n / rate + 30.0)
        pub.wait(60)
        time.sleep(0.5)
    return stats(latencies, n)


def tf_tick(repeats: int, objects: int = 50) -> dict:
    robot = RobotModel.builtin("panda")
    rng = np.random.default_rng(0)
    poses = [
        geometry.transform(geometry.axis_angle((0, 0, 1), float(a)), (x, y, 0.0))
        for a, x, y in rng.uniform(-1, 1, (objects, 3))
    ]
    with Node("bench_tf", env={"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}) as node:
        tf = TfBroadcaster(node)
        build, total = [], []
        for _ in range(repeats):
            t0 = time.perf_counter()
            t = time.time()
            links = robot.link_poses(robot.home)
            frames = [stamped("panda_link0", k, m, t) for k, m in links.items()]
            frames += [stamped(WORLD, f"tray#{i}", m, t) for i, m in enumerate(poses)]
            t1 = time.perf_counter()
            tf.send(frames)
            t2 = time.perf_counter()
            build.append(t1 - t0)
            total.append(t2 - t0)
        size = len(TFMessage(frames).serialize())

    def us(x: list[float]) -> dict:
        a = np.array(x) * 1e6
        values = {"p50": np.median(a), "p99": np.percentile(a, 99), "max": a.max()}
        return {k: round(float(v), 1) for k, v in values.items()}

    return {
        "frames": len(frames),
        "message_bytes": size,
        "per_tick_us": us(total),
        "build_only_us": us(build),
        "share_of_a_20ms_tick": round(float(np.median(total)) / 0.02, 4),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print JSON (always written)")
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--rate", type=float, default=1000.0)
    parser.add_argument("--tf-repeats", type=int, default=2000)
    args = parser.parse_args()
    n = int(args.seconds * args.rate)
    with tempfile.TemporaryDirectory() as tmp:
        env = loopback.loopback_env(Path(tmp), loopback.random_domain_id())
        peer = rclpy_to_rclpy(env, n, args.rate)
        out = pbd_to_rclpy(env, n, args.rate)
        back = rclpy_to_pbd(env, n, args.rate)
    peer_p99 = peer["latency_ms"]["p99"]
    result = {
        "benchmark": "ros2",
        "rate_hz": args.rate,
        "seconds": args.seconds,
        "load_average_1min": round(os.getloadavg()[0], 2),
        "cpus": os.cpu_count(),
        "rclpy_to_rclpy": peer,
        "pbd_to_rclpy": out,
        "rclpy_to_pbd": back,
        "p99_ratio_vs_rclpy": {
            "pbd_to_rclpy": round(out["latency_ms"]["p99"] / peer_p99, 3) if peer_p99 else None,
            "rclpy_to_pbd": round(back["latency_ms"]["p99"] / peer_p99, 3) if peer_p99 else None,
        },
        "tf_tick_50_objects": tf_tick(args.tf_repeats),
    }
    results = ROOT / "benchmarks" / "results"
    results.mkdir(exist_ok=True)
    (results / "ros2.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    print(json.dumps(result, indent=2 if args.json else None))


if __name__ == "__main__":
    main()
