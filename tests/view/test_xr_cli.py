"""``pbd view --xr`` and ``pbd teach --input xr`` from the command line: the page over
HTTPS with the certificate made on first use, and clear errors with exit code 2."""

from __future__ import annotations

import os
import ssl
import stat
import subprocess
import urllib.request
from pathlib import Path

import pytest
from interruptible import PBD, interrupt, reaped
from typer.testing import CliRunner

from pbd.cli import app
from pbd.view.xr_assets import MODULES_ENV, ModulesMissing, modules_dir

from .conftest import CELL, REPO

runner = CliRunner()


def _have_three() -> bool:
    try:
        modules_dir()
    except ModulesMissing:
        return False
    return True


@pytest.mark.parametrize("command", [["view", "--xr"], ["teach", "--input", "xr"]])
def test_without_the_npm_packages_it_says_which_command_installs_them(
    examples: Path, tmp_path: Path, command: list[str], monkeypatch
) -> None:
    monkeypatch.setenv(MODULES_ENV, str(tmp_path / "empty"))
    args = [*command, "--cell", str(examples / CELL)]
    if command[0] == "teach":
        args += ["--objects", str(examples / "objects" / "trays.json")]
    result = runner.invoke(app, args)
    assert result.exit_code == 2, result.output
    assert "make xr" in result.output and "three" in result.output
    assert "Traceback" not in result.output


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["teach", "--input", "xr://127.0.0.1:99999"], "port 0 to 65535"),
        (["view", "--xr", "--tls-cert", "c.pem"], "go together"),
        (["view", "--tls-cert", "c.pem", "--tls-key", "k.pem"], "are for --xr"),
    ],
)
def test_bad_xr_options_are_usage_errors(examples: Path, args: list[str], message: str) -> None:
    if args[0] == "teach" and not _have_three():
        pytest.skip("the npm packages are not installed (make xr)")
    args = [*args, "--cell", str(examples / CELL)]
    if args[0] == "teach":
        args += ["--objects", str(examples / "objects" / "trays.json")]
    result = runner.invoke(app, args)
    assert result.exit_code == 2, result.output
    assert message in result.output and "Traceback" not in result.output


@pytest.mark.skipif(not _have_three(), reason="the npm packages are not installed (make xr)")
def test_view_xr_serves_the_page_with_a_kept_certificate(examples: Path, tmp_path: Path) -> None:
    token = tmp_path / "token"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    cmd = [*PBD, "view", "--cell", str(examples / CELL), "--port", "0", "--xr",
           "--xr-port", "0", "--token-file", str(token)]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env)  # fmt: skip
    err = ""
    with reaped(proc):
        lines = []
        while not any(line.startswith("xr: https://") for line in lines):
            line = proc.stderr.readline()
            assert line, f"pbd view exited: {''.join(lines)}"
            lines.append(line)
        url = next(line for line in lines if line.startswith("xr: https://")).split()[1]
        cert = token.with_name("token.xr-cert.pem")
        key = token.with_name("token.xr-key.pem")
        assert any("made a self-signed certificate" in line for line in lines)
        assert stat.S_IMODE(key.stat().st_mode) == 0o600
        context = ssl.create_default_context(cafile=str(cert))
        context.check_hostname = False  # the certificate names this host, the test dials 127.0.0.1
        with urllib.request.urlopen(url, context=context, timeout=30) as response:
            assert response.status == 200 and b"/xr/xr.js" in response.read()
        with urllib.request.urlopen(
            url + "modules/three/build/three.module.js", context=context, timeout=30
        ) as response:
            assert response.headers["Content-Type"].startswith("text/javascript")
        for path in ("modules/three/../../package.json", "modules/other/x.js", "nope"):
            with pytest.raises(urllib.error.HTTPError) as refused:
                urllib.request.urlopen(url + path, context=context, timeout=30)
            assert refused.value.code == 404
        _, err = interrupt(proc, 30)
    assert proc.returncode == 0, err
    assert "Traceback" not in err
