"""What every benchmark records of the machine it ran on."""

from __future__ import annotations

from importlib import metadata


def version(package: str) -> str:
    """The installed version of ``package``, ``?`` when it is not installed."""
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return "?"
