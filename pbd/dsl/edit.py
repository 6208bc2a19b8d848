"""Changing one member of a JSON file in place, leaving every other byte as it was.

A calibration rewrites one value of a file people keep under version control and
format by hand; rewriting the whole document would reorder and reformat it, and its
diff would hide the change. The member is found through the located reader
(:mod:`pbd.dsl.jsonsource`) and its text replaced (or inserted after a sibling),
indented like its neighbours.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from pbd.dsl.cell import MountCalibration
from pbd.dsl.diagnostics import pointer_join
from pbd.dsl.geometry_types import Pose
from pbd.dsl.jsonsource import parse_json
from pbd.dsl.validate import validate_paths
from pbd.files import write_atomic


def set_member(text: str, parent: str, key: str, value: Any, *, after: str) -> str:
    """``text`` with ``parent``'s member ``key`` set to ``value`` (JSON pointer ``parent``
    to an object). A new member goes right after the member ``after``, which must exist.
    Raises KeyError when ``parent`` or ``after`` is not in the document."""
    _, source = parse_json(text)
    starts = _line_starts(text)
    target = pointer_join(parent, key)
    anchor = target if target in source.positions else pointer_join(parent, after)
    if anchor not in source.positions:
        raise KeyError(anchor)
    line, col = source.key_positions[anchor]
    key_offset = starts[line - 1] + col - 1
    line_text = text[starts[line - 1] : key_offset]
    indent = line_text if not line_text.strip() else None  # None: not one member per line
    vline, vcol = source.positions[anchor]
    start = starts[vline - 1] + vcol - 1
    _, end = json.JSONDecoder().raw_decode(text, start)
    rendered = _render(value, indent, _unit(text))
    if anchor == target:
        return text[:start] + rendered + text[end:]
    sep = f",\n{indent}" if indent is not None else ", "
    return text[:end] + f"{sep}{json.dumps(key)}: {rendered}" + text[end:]


def _render(value: Any, indent: str | None, unit: int) -> str:
    if indent is None:
        return json.dumps(value)
    lines = json.dumps(value, indent=unit).split("\n")
    return "\n".join([lines[0], *(indent + line for line in lines[1:])])


def _unit(text: str) -> int:
    """The file's indent step: the smallest indentation of any line (2 if none)."""
    widths = [len(line) - len(line.lstrip(" ")) for line in text.split("\n") if line.strip()]
    return min((w for w in widths if w > 0), default=2)


def _line_starts(text: str) -> list[int]:
    starts = [0]
    for i, c in enumerate(text):
        if c == "\n":
            starts.append(i + 1)
    return starts


class EditRejected(ValueError):
    """The edited file would not validate; the original is left as it was."""


def write_camera_intrinsics(
    cell_path: Path,
    size: tuple[int, int],
    focal: tuple[float, float],
    centre: tuple[float, float],
    distortion: list[float],
) -> None:
    """Set the cell file's ``camera`` intrinsics (``width``, ``height``, ``fx``, ``fy``,
    ``cx``, ``cy``, ``distortion``) as a calibration measured them, atomically and
    validated, every other byte of the file as it was."""
    text = cell_path.read_text(encoding="utf-8")
    values = {
        "width": int(size[0]),
        "height": int(size[1]),
        "fx": round(float(focal[0]), 6),
        "fy": round(float(focal[1]), 6),
        "cx": round(float(centre[0]), 6),
        "cy": round(float(centre[1]), 6),
        "distortion": [round(float(d), 10) for d in distortion],
    }
    for key, value in values.items():
        text = set_member(text, "/camera", key, value, after="mount")
    write_atomic(cell_path, text, check=_still_a_cell_file)


def _still_a_cell_file(tmp: Path) -> None:
    errors = [d for r in validate_paths([tmp]) for d in r.diagnostics if d.severity == "error"]
    if errors:
        raise EditRejected("; ".join(f"{d.pointer}: {d.message}" for d in errors))


def write_camera_mount(
    cell_path: Path, frame_T_camera: np.ndarray, calibration: MountCalibration
) -> None:
    """Set the cell file's ``camera.mount`` and ``camera.mount_calibration``, atomically:
    the new text must validate as a cell file before it replaces the old one, and every
    other byte of the file stays as it was."""
    text = cell_path.read_text(encoding="utf-8")
    mount = Pose.from_matrix("tool", np.asarray(frame_T_camera, dtype=float))
    mount_json = {
        "frame": "tool",
        "position": {k: round(getattr(mount.position, k), 7) for k in "xyz"},
        "orientation": {k: round(getattr(mount.orientation, k), 10) for k in "xyzw"},
    }
    text = set_member(text, "/camera", "mount", mount_json, after="mount")
    text = set_member(
        text, "/camera", "mount_calibration", calibration.model_dump(mode="json"), after="mount"
    )
    write_atomic(cell_path, text, check=_still_a_cell_file)
