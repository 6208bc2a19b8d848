"""What ``pbd view --xr`` and ``pbd teach --input xr`` share: the page's files, its
certificate, the twin of the cell and the banner with the pairing.

Every failure here is the environment's (the npm packages not installed, no
certificate can be made or loaded, the port taken): a one-line error and exit 2.
"""

from __future__ import annotations

import os
import ssl
import time
from pathlib import Path
from typing import Any

import typer

from pbd.auth import SessionSecret
from pbd.cell.cell_file import static_bodies
from pbd.cell.interfaces import Cell
from pbd.cli.common import fail_usage
from pbd.cli.pairing import reachable_host, session_secret, show_pairing
from pbd.cli.xr_options import DEFAULT_PORT
from pbd.dsl.cell import CellFile
from pbd.dsl.objects import ObjectType
from pbd.teach.sources import InputError, tls_context
from pbd.view.xr_assets import ModulesMissing, PageFiles
from pbd.view.xr_certificate import CertificateUnavailable, certificate_paths, ensure_certificate
from pbd.view.xr_server import XrServer
from pbd.view.xr_twin import XrTwin, planned_path

PUBLISH_HZ = 30.0
"""How often a watching page gets the twin's state, wall clock (the desktop view's rate)."""


def page_files(what: str) -> PageFiles:
    """The page's files, or exit 2 saying which command installs the packages."""
    try:
        return PageFiles()
    except ModulesMissing as exc:
        fail_usage(f"{what}: {exc}")


def default_certificate_dir() -> Path:
    """Where the certificate is kept without ``--token-file``: the user's config folder."""
    base = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(base) / "pbd"


def xr_tls(
    host: str, token_file: Path | None, cert: Path | None, key: Path | None
) -> ssl.SSLContext:
    """The page's TLS context: the user's ``--tls-cert/--tls-key``, else the kept
    self-signed one (made now on first use, and said so)."""
    if cert is None:
        cert, key = certificate_paths(token_file or default_certificate_dir() / "xr")
        try:
            if ensure_certificate(cert, key, [host]):
                typer.echo(
                    f"xr: made a self-signed certificate {cert} (trust it once on the "
                    "headset: docs/viewer.md, 'The headset page')",
                    err=True,
                )
        except CertificateUnavailable as exc:
            fail_usage(f"xr: {exc}")
    try:
        return tls_context(cert, key)  # type: ignore[arg-type]
    except (OSError, ValueError) as exc:  # ssl.SSLError is an OSError
        fail_usage(f"xr: cannot load the certificate {cert} and key {key}: {exc}")


def xr_address(spec: str) -> tuple[str, int]:
    """``xr`` (127.0.0.1:8443) or ``xr://HOST:PORT`` (port 0: any free one)."""
    if spec == "xr":
        return "127.0.0.1", DEFAULT_PORT
    rest = spec[len("xr://") :].rstrip("/")
    host, sep, port = rest.rpartition(":")
    if not sep or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise InputError(f"expected xr or xr://HOST:PORT (port 0 to 65535), found {spec!r}")
    return host.strip("[]") or "127.0.0.1", int(port)


def cell_twin(sim: Cell, cell: Path, cell_file: CellFile, objects: dict[str, ObjectType]) -> XrTwin:
    """The twin of the cell as the page draws it (the viewer's URDF and obstacles)."""
    from pbd.cli.view import cell_urdf

    return XrTwin(
        sim,
        objects=objects,
        urdf=cell_urdf(cell_file, cell.parent),
        obstacles=static_bodies(cell_file, cell.parent),
    )


def announce(url: str, secret: SessionSecret | None, what: str) -> None:
    """The page's address on stderr, and the pairing (code, QR, tokenised URL) if any."""
    typer.echo(f"xr: {url} ({what})", err=True)
    if secret is not None:
        show_pairing(secret, "the XR page", f"{url}?token={secret.token}")


def page_url(host: str, port: int) -> str:
    """The page's address as other machines reach it."""
    name = reachable_host(host)
    return f"https://{f'[{name}]' if ':' in name else name}:{port}/"


class HeadsetView:
    """``pbd view --xr`` and ``pbd run --xr``: the headset page watching the cell (its
    controllers move nothing: teaching is ``pbd teach --input xr``); watching a run
    (:meth:`watch`), the objects where the scene memory believes them, the running
    steps' targets, the planned path of the arm's trajectory and the camera's points."""

    def __init__(self, sim: Cell, twin: XrTwin, server: XrServer, world_T_input) -> None:
        self.sim, self.twin, self.server = sim, twin, server
        self.world_T_input = world_T_input
        self.engine: Any = None
        self._path: tuple[object, list] = (None, [])
        self._frame: object = None
        self._due = 0.0

    @classmethod
    def start(
        cls,
        sim: Cell,
        cell: Path,
        cell_file: CellFile,
        objects: dict[str, ObjectType],
        files: PageFiles,
        host: str,
        port: int,
        token_file: Path | None,
        tls_cert: Path | None,
        tls_key: Path | None,
    ) -> HeadsetView:
        from pbd.teach.registration import load_registration
        from pbd.teach.xr_input import unregistered

        secret = session_secret(host, token_file)
        tls = xr_tls(host, token_file, tls_cert, tls_key)
        twin = cell_twin(sim, cell, cell_file, objects)
        try:
            server = XrServer(files, twin.scene_message(), ssl_context=tls, host=host,
                              port=port, secret=secret)  # fmt: skip
        except OSError as exc:
            fail_usage(f"cannot serve the headset page on {host}:{port}: {exc}")
        registered = load_registration(cell, "controller")
        world_T_input = registered if registered is not None else unregistered(sim.table)
        announce(page_url(host, server.port), secret, "the headset page; watch only")
        return cls(sim, twin, server, world_T_input)

    def watch(self, engine: Any) -> None:
        """Show ``engine``'s run (a :class:`~pbd.bt.engine.Engine`) from now on."""
        self.engine = engine

    def publish(self) -> None:
        """The cell's current state to the connected pages (and a new camera frame's
        points, when the camera gives depth)."""
        engine = self.engine
        if engine is None:
            self.server.publish_state(self.twin.state_message(world_T_input=self.world_T_input))
            return
        goal = self.sim.arm.goal
        if self._path[0] is not goal:
            self._path = (goal, planned_path(self.sim))
        state = self.twin.state_message(
            memory=engine.memory,
            world_T_input=self.world_T_input,
            targets=engine.target_frames(),
            path=self._path[1],
        )
        self.server.publish_state(state)
        frame = engine.ctx.eyes.last_frame
        if frame is not None and frame is not self._frame:
            self._frame = frame
            cloud = self.twin.cloud_message(frame)
            if cloud is not None:
                self.server.publish_cloud(cloud)

    def publish_if_due(self) -> None:
        """:meth:`publish`, at most :data:`PUBLISH_HZ` times a second of wall time."""
        now = time.monotonic()
        if now >= self._due:
            self._due = now + 1.0 / PUBLISH_HZ
            self.publish()

    def close(self) -> None:
        self.server.close()
