"""Small builders for DSL tests: copy the examples, mutate a file's JSON, validate.

Tests build their damaged files from the real examples instead of committing
fixture files, so a change to the examples is exercised everywhere at once.
"""

from __future__ import annotations

import copy
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from examples_copy import copy_examples_to

from pbd import geometry
from pbd.dsl import Diagnostic, FileReport, validate_paths

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = REPO / "examples"

IDENTITY = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}


def copy_examples(dest: Path) -> Path:
    """A private copy of ``examples/`` (with its includes) under ``dest``."""
    root = dest / "examples"
    copy_examples_to(root)
    return root


def read(path: Path) -> Any:
    return json.loads(path.read_text(encoding="utf-8"))


def write(path: Path, data: Any) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    return path


def edit(path: Path, change: Callable[[Any], object]) -> Path:
    """Apply ``change`` to the parsed JSON of ``path`` (in place) and write it back."""
    data = read(path)
    change(data)
    return write(path, data)


def check(*paths: Path, strict: bool = False) -> list[FileReport]:
    return validate_paths(list(paths), strict=strict)


def diagnostics(reports: list[FileReport], code: str | None = None) -> list[Diagnostic]:
    """Every diagnostic of every report (of one code, if given)."""
    return [d for r in reports for d in r.diagnostics if code is None or d.code == code]


def codes(reports: list[FileReport]) -> set[str]:
    return {d.code for d in diagnostics(reports)}


def report_of(reports: list[FileReport], path: Path) -> FileReport:
    """The report whose file is ``path`` (reports name files as they were given)."""
    for r in reports:
        if Path(r.file).resolve() == path.resolve():
            return r
    raise AssertionError(f"no report for {path}: {[r.file for r in reports]}")


def position_of(text: str, needle: str, nth: int = 0) -> tuple[int, int]:
    """1-based line and column of the ``nth`` occurrence of ``needle`` in ``text``."""
    at = -1
    for _ in range(nth + 1):
        at = text.index(needle, at + 1)
    line = text.count("\n", 0, at) + 1
    column = at - (text.rfind("\n", 0, at) + 1) + 1
    return line, column


def pose(frame: str, xyz: tuple[float, float, float], quat: dict | None = None) -> dict:
    x, y, z = xyz
    return {
        "frame": frame,
        "position": {"x": x, "y": y, "z": z},
        "orientation": dict(quat or IDENTITY),
    }


def quat_of(rotation) -> dict:
    """File form of a rotation matrix."""
    x, y, z, w = geometry.matrix_to_quat(rotation)
    return {"x": x, "y": y, "z": z, "w": w}


def minimal_task(**fields: Any) -> dict:
    """The smallest valid task; ``fields`` replace or add top-level entries."""
    task = {"schema_version": 1, "name": "t", "steps": [{"type": "Wait", "duration": 1.0}]}
    task.update(copy.deepcopy(fields))
    return task
