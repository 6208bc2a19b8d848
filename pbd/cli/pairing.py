"""Pairing in the terminal: the session secret of a networked input or viewer, shown once.

A server bound beyond loopback always gets a secret; on loopback it gets one
only with ``--token-file`` (see the threat model in docs/teach.md). The
secret lives in this process; ``--token-file`` is the one way to keep it
(created 0600 if missing, read if present, so senders can read it too).
"""

from __future__ import annotations

import io
import socket
from pathlib import Path
from urllib.parse import quote

import typer

from pbd.auth import AuthError, SessionSecret, is_loopback, load_or_create
from pbd.cli.common import fail_usage

UNSPECIFIED = ("0.0.0.0", "::", "")


def session_secret(host: str, token_file: Path | None) -> SessionSecret | None:
    """The secret for a server on ``host``: the token file's, a new one off loopback, or None."""
    if token_file is not None:
        try:
            return load_or_create(token_file)[0]
        except AuthError as exc:
            fail_usage(f"--token-file: {exc}")
        except OSError as exc:
            fail_usage(f"--token-file {token_file}: {exc.strerror or exc}")
    return None if is_loopback(host) else SessionSecret.generate()


def reachable_host(host: str) -> str:
    """The name other machines use for a server bound to ``host`` (this host's for 0.0.0.0)."""
    return socket.gethostname() if host in UNSPECIFIED else host


def stream_pairing_url(scheme: str, host: str, port: int, secret: SessionSecret) -> str:
    """What a sender needs in one string: where to send and the token (the QR code's content)."""
    name = reachable_host(host)
    name = f"[{name}]" if ":" in name else name
    return f"{scheme}://{name}:{port}/?token={quote(secret.token)}"


def qr_text(content: str) -> str:
    """``content`` as a QR code drawn with block characters (two rows per line)."""
    import segno

    out = io.StringIO()
    segno.make(content, error="m").terminal(out=out, compact=True)
    return out.getvalue()


def show_pairing(secret: SessionSecret, what: str, url: str) -> None:
    """Print the pairing code, the QR code of ``url`` and ``url`` itself, on stderr."""
    typer.echo(f"pairing: {what} accepts only paired senders", err=True)
    typer.echo(f"  pairing code: {secret.pairing_code}", err=True)
    typer.echo(qr_text(url), err=True, nl=False)
    typer.echo(f"  {url}", err=True)
