"""Command-line latency: ``pbd --help`` and ``pbd validate TASK`` against the peer.

The peer is what any typer command validating JSON with pydantic pays before it does
anything: ``python -c "import pydantic, jsonschema, typer"``. The three commands run
interleaved (one of each per round, ``--rounds`` rounds) so they see the same machine;
the bar (DESIGN.md) is each pbd command's median at most 3x the peer's.

    python benchmarks/cli_latency.py --json [--rounds 15]

prints one JSON object and writes it to benchmarks/results/cli_latency.json.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TASK = ROOT / "examples" / "wafer_tray_stacking.json"
PBD = [sys.executable, "-c", "from pbd.cli import main; main()"]
COMMANDS = {
    "peer_import_pydantic_jsonschema_typer": [
        sys.executable, "-c", "import pydantic, jsonschema, typer",
    ],
    "pbd_help": [*PBD, "--help"],
    "pbd_validate_task": [*PBD, "validate", str(TASK)],
}  # fmt: skip


def wall_time(argv: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(argv, check=True, capture_output=True, cwd=ROOT)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print the JSON result")
    parser.add_argument("--rounds", type=int, default=15)
    args = parser.parse_args()
    for argv in COMMANDS.values():  # warm the file cache and the bytecode
        wall_time(argv)
    times: dict[str, list[float]] = {name: [] for name in COMMANDS}
    for _ in range(args.rounds):
        for name, argv in COMMANDS.items():
            times[name].append(wall_time(argv))
    peer = statistics.median(times["peer_import_pydantic_jsonschema_typer"])
    result = {
        "benchmark": "cli_latency",
        "rounds": args.rounds,
        "median_s": {n: round(statistics.median(t), 4) for n, t in times.items()},
        "max_s": {n: round(max(t), 4) for n, t in times.items()},
        "over_peer": {
            n: round(statistics.median(t) / peer, 2)
            for n, t in times.items()
            if n != next(iter(COMMANDS))
        },
        "machine": {"cpus": os.cpu_count(), "load_average_1min": round(os.getloadavg()[0], 2)},
    }
    result["bars"] = {"within_3x_of_peer": all(r <= 3.0 for r in result["over_peer"].values())}
    out = ROOT / "benchmarks" / "results" / "cli_latency.json"
    out.write_text(json.dumps(result) + "\n", encoding="utf-8")
    if args.json:
        print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
