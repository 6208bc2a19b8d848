"""The examples copied as a checkout holds them: ``schemas/`` beside the folder, so
the copies' ``$schema`` paths resolve (validate warns where one does not)."""

from __future__ import annotations

import shutil
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def copy_examples_to(root: Path) -> Path:
    """``examples/`` copied to ``root``, and ``schemas/`` to the folder beside it."""
    shutil.copytree(REPO / "examples", root)
    schemas = Path(root).parent / "schemas"
    if not schemas.exists():
        shutil.copytree(REPO / "schemas", schemas)
    return Path(root)
