"""The headset page's command-line options that ``pbd view`` and ``pbd run`` share
(light: the page's server is imported only when ``--xr`` is given)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from pbd.cli.common import fail_usage

DEFAULT_PORT = 8443

XrFlag = Annotated[
    bool, typer.Option("--xr", help="also serve the headset page (WebXR, HTTPS) on --xr-port")
]
XrPort = Annotated[
    int, typer.Option("--xr-port", help="port of the headset page (0: any free port)")
]
TlsCert = Annotated[
    Path | None,
    typer.Option(
        "--tls-cert",
        help="PEM certificate of the headset page (default: a self-signed one made on "
        "first use, kept beside --token-file or in the user's config folder)",
    ),
]
TlsKey = Annotated[Path | None, typer.Option("--tls-key", help="PEM private key for --tls-cert")]


def check_options(xr: bool, xr_port: int, tls_cert: Path | None, tls_key: Path | None) -> None:
    """The headset page's options together, or exit 2 saying what is wrong."""
    if (tls_cert is None) != (tls_key is None):
        fail_usage("--tls-cert and --tls-key go together")
    if tls_cert is not None and not xr:
        fail_usage("--tls-cert and --tls-key are for --xr")
    if not 0 <= xr_port <= 65535:
        fail_usage(f"--xr-port {xr_port}: expected 0 to 65535")
