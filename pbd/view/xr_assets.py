"""The XR page's files: the page itself (``pbd/view/xr_page/``) and three.js from npm.

three.js is installed by the project's own ``package.json``/``package-lock.json``
(``make xr``, i.e. ``npm ci --omit=dev``, in the checkout): nothing of it is copied
into the repository. The page imports it by URL under ``/modules/three/`` through
an import map; only the packages in :data:`PACKAGES` are served, and only files
inside them. ``iwer`` (the headset emulator) is a development dependency: served
when installed, for the tests and the benchmark that inject it, never imported by
the page itself.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

PAGE_DIR = Path(__file__).with_name("xr_page")
PACKAGES = ("three", "iwer")
REQUIRED = ("three",)
MODULES_ENV = "PBD_XR_MODULES"
"""A ``node_modules`` folder to use instead of the checkout's (an installed pbd)."""
INSTALL_HINT = "make xr (npm ci --omit=dev in the pbd checkout)"

TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".json": "application/json",
    ".png": "image/png",
}


class ModulesMissing(RuntimeError):
    """The page's npm packages are not installed (the message says how to install them)."""


@dataclass(frozen=True)
class Asset:
    """One file to send: its bytes, content type and whether browsers may cache it."""

    body: bytes
    content_type: str
    cacheable: bool


def modules_dir() -> Path:
    """The ``node_modules`` holding three.js; raises ModulesMissing with the command."""
    override = os.environ.get(MODULES_ENV)
    root = Path(override) if override else Path(__file__).resolve().parents[2] / "node_modules"
    missing = [p for p in REQUIRED if not (root / p / "package.json").is_file()]
    if missing:
        raise ModulesMissing(
            f"the XR page's JavaScript packages ({', '.join(missing)}) are not installed "
            f"in {root}: run {INSTALL_HINT}"
        )
    return root


class PageFiles:
    """Resolves URL paths to the page's files (``/``, ``/xr/…``) and packages (``/modules/…``)."""

    def __init__(self, modules: Path | None = None) -> None:
        self.modules = modules if modules is not None else modules_dir()

    def get(self, url_path: str) -> Asset | None:
        """The file for ``url_path`` (query stripped), or None (not found, outside, ``..``)."""
        path = url_path.split("?", 1)[0]
        if path in ("/", "/index.html"):
            return self._read(PAGE_DIR, "index.html", cacheable=False)
        if path.startswith("/xr/"):
            return self._read(PAGE_DIR, path[len("/xr/") :], cacheable=False)
        if path.startswith("/modules/"):
            package, _, rest = path[len("/modules/") :].partition("/")
            if package in PACKAGES:
                return self._read(self.modules / package, rest, cacheable=True)
        return None

    @staticmethod
    def _read(root: Path, relative: str, *, cacheable: bool) -> Asset | None:
        if not relative or "\\" in relative:
            return None
        base = root.resolve()
        target = (base / relative).resolve()
        if not target.is_relative_to(base) or not target.is_file():
            return None
        kind = TYPES.get(target.suffix)
        if kind is None:
            return None
        return Asset(target.read_bytes(), kind, cacheable)
