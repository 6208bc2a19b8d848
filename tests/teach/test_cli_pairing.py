"""Pairing from the command line: ``pbd teach --input ws://...`` and ``pbd view`` with a token.

The servers run as real subprocesses on loopback; ``--token-file`` makes them
require the token there (the same path a LAN binding takes without it).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from interruptible import PBD, interrupt, reaped
from typer.testing import CliRunner
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from pbd.auth import SessionSecret
from pbd.cli import app
from pbd.cli.pairing import qr_text, session_secret, stream_pairing_url
from pbd.teach.sources import CLOSE_REASON, stream_message

from .helpers import ROOT, copy_examples

runner = CliRunner()


def _pbd(*args: str) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [*PBD, *args]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env)  # fmt: skip


def _read_until(stream, pattern: str, timeout: float = 120.0) -> tuple[re.Match, str]:
    seen = ""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        line = stream.readline()
        if not line:
            break
        seen += line
        match = re.search(pattern, line)
        if match:
            return match, seen
    raise AssertionError(f"no line matching {pattern!r} in:\n{seen}")


def test_a_secret_off_loopback_none_on_it_unless_a_token_file(tmp_path: Path) -> None:
    assert session_secret("127.0.0.1", None) is None
    assert session_secret("::1", None) is None
    a, b = session_secret("0.0.0.0", None), session_secret("192.168.1.7", None)
    assert a is not None and b is not None and a != b  # a new one per session
    path = tmp_path / "token"
    kept = session_secret("127.0.0.1", path)
    assert kept is not None and session_secret("0.0.0.0", path) == kept
    url = stream_pairing_url("udp", "10.0.0.2", 9000, kept)
    assert url == f"udp://10.0.0.2:9000/?token={kept.token}"
    assert qr_text(url).count("\n") > 10


def test_a_bad_token_file_or_tls_flags_are_usage_errors(tmp_path: Path) -> None:
    examples = copy_examples(tmp_path)
    bad = tmp_path / "bad"
    bad.write_text("hello\n")
    base = ["teach", "--cell", str(examples / "cells" / "sim_panda.json"),
            "--objects", str(examples / "objects" / "trays.json")]  # fmt: skip
    for extra, expected in (
        (["--input", "udp://127.0.0.1:0", "--token-file", str(bad)], "not a pairing token"),
        (["--input", "wss://127.0.0.1:0", "--tls-cert", str(bad)], "go together"),
        (["--input", "ws://127.0.0.1:0", "--tls-cert", str(bad), "--tls-key", str(bad)],
         "for --input wss://"),
        (["--input", "wss://127.0.0.1:0"], "wss:// needs a certificate"),
    ):  # fmt: skip
        result = runner.invoke(app, [*base, *extra])
        assert result.exit_code == 2, (extra, result.output)
        assert expected in result.output, (extra, result.output)
        assert "Traceback" not in result.output


def test_teach_over_websocket_pairs_and_counts_the_refused(tmp_path: Path) -> None:
    examples = copy_examples(tmp_path)
    token_file = tmp_path / "token"
    proc = _pbd(
        "teach", "--cell", str(examples / "cells" / "sim_panda.json"),
        "--objects", str(examples / "objects" / "trays.json"),
        "--input", "ws://127.0.0.1:0", "--token-file", str(token_file), "--json",
    )  # fmt: skip
    with reaped(proc):
        match, banner = _read_until(proc.stderr, r"ws://127\.0\.0\.1:(\d+)/\?token=(\w+)")
        port, token = int(match.group(1)), match.group(2)
        secret = SessionSecret.parse(token_file.read_text())
        assert token == secret.token and secret.pairing_code in banner
        with connect(f"ws://127.0.0.1:{port}/", open_timeout=30) as ws:
            with pytest.raises(ConnectionClosed) as exc:
                for _ in range(200):
                    ws.send(stream_message(np.eye(4), True, time.monotonic(), ["close"]))
                    time.sleep(0.01)
            assert exc.value.rcvd.reason == CLOSE_REASON
        with connect(f"ws://127.0.0.1:{port}/?token={token}", open_timeout=30) as ws:
            for k in range(5):
                ws.send(stream_message(np.eye(4), True, float(k)))
            ws.send(b"{not json")
            time.sleep(1.0)
        out, err = interrupt(proc, 60)
    assert proc.returncode == 0, err
    report = json.loads(out[out.index("{") :])
    assert report["input"] == {"received": 7, "malformed": 1, "unauthenticated": 1,
                               "replayed": 0, "out_of_order": 0}  # fmt: skip


def test_view_with_a_token_file_prints_the_pairing_url(tmp_path: Path) -> None:
    examples = copy_examples(tmp_path)
    token_file = tmp_path / "token"
    proc = _pbd("view", "--cell", str(examples / "cells" / "sim_panda.json"), "--port", "0",
                "--token-file", str(token_file))  # fmt: skip
    with reaped(proc):
        match, banner = _read_until(proc.stderr, r"(http://127\.0\.0\.1:\d+/\?websocket=\S+)")
        secret = SessionSecret.parse(token_file.read_text())
        assert secret.pairing_code in banner
        assert secret.token in match.group(1)
        assert proc.stdout.readline().startswith("viewer: ")  # serving: Ctrl-C is handled
        _, err = interrupt(proc, 60)
    assert proc.returncode == 0, err
    assert "warning" not in banner + err  # loopback: no exposure warning
