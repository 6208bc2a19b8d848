"""``python -m pbd.devices.sim KIND WHERE``: a simulator as its own process.

The benchmark runs the device in a separate process, as a real device is,
so the driver's latency and CPU share are not mixed with the simulator's.
Prints the URL to open on the first line of stdout; stops on SIGTERM/SIGINT
and then prints the firmware's counters as one JSON line.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading

from pbd.devices.sim.runner import KINDS, make_simulator, run_simulator


def main(argv: list[str] | None = None) -> int:
    """Parse arguments and serve until stopped."""
    parser = argparse.ArgumentParser(prog="python -m pbd.devices.sim")
    parser.add_argument("kind", choices=KINDS)
    parser.add_argument("where", help="pty or tcp://127.0.0.1:PORT")
    parser.add_argument("--seconds", type=float, default=None)
    parser.add_argument("--force", type=float, default=0.0)
    args = parser.parse_args(argv)
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    try:
        sim = make_simulator(args.kind, force_n=args.force)
        run_simulator(
            sim,
            args.where,
            seconds=args.seconds,
            stop=stop,
            on_ready=lambda url: print(url, flush=True),
        )
    except (ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(sim.report()), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
