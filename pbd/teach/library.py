"""Saving taught parameters into an object library file: checked, atomic, diffable.

The file is edited as JSON (its other content, key order and formatting
kept: two-space indent, one value per line, as the examples are written), the
taught block is checked with the compiler's frame rules before anything is
written, the new text is written to a temporary file next to the library and
validated there (includes resolve from the same folder), and only then
renamed over the library: a crash or a refused check leaves the old file.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from pbd.dsl.frame_checks import check_grasp, check_place
from pbd.dsl.objects import GraspParams, ObjectType, PlaceParams, Provenance
from pbd.dsl.rules import FrameRules
from pbd.dsl.validate import validate_paths
from pbd.files import write_atomic


@dataclass(frozen=True)
class Finding:
    """One result of the frame rules on a taught block."""

    severity: str
    code: str
    message: str
    pointer: str


class TeachRejected(Exception):
    """The taught parameters break the frame rules or the file would not validate."""

    def __init__(self, findings: list[Finding]) -> None:
        self.findings = findings
        super().__init__("; ".join(f"{f.code}: {f.message}" for f in findings))


def check_taught(
    obj: ObjectType,
    rules: FrameRules,
    grasp: GraspParams | None = None,
    place: tuple[str, PlaceParams] | None = None,
) -> list[Finding]:
    """Every finding of ``check_grasp`` / ``check_place`` on what was taught."""
    found: list[Finding] = []
    if grasp is not None:
        check_grasp(
            obj,
            grasp,
            rules,
            lambda s, c, m, p: found.append(Finding(s, c, m, f"/grasp{p}")),
        )
    if place is not None:
        target, params = place
        holder = obj if grasp is None else obj.model_copy(update={"grasp": grasp})
        check_place(
            holder,
            params,
            rules,
            lambda s, c, m, p: found.append(Finding(s, c, m, f"/place_on/{target}{p}")),
        )
    return found


def read_library(path: Path) -> dict:
    """The library file as JSON (raises ValueError with the file's name when it is not)."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: cannot read the object library: {exc}") from None
    if not isinstance(data, dict) or data.get("kind") != "objects":
        raise ValueError(f"{path}: not an object library (kind must be 'objects')")
    return data


def library_rules(data: dict) -> FrameRules:
    return FrameRules.model_validate(data.get("frame_rules", {}))


def _dump(model) -> dict:
    return model.model_dump(mode="json", by_alias=True, exclude_none=True)


def save_taught(
    path: Path,
    obj: ObjectType,
    *,
    grasp: GraspParams | None = None,
    place: tuple[str, PlaceParams] | None = None,
    provenance: Provenance,
) -> list[Finding]:
    """Check, then write the grasp and/or placement of ``obj`` into the library at ``path``.

    Returns the warnings; raises :class:`TeachRejected` on any error (nothing
    is written) and ValueError if the object is not defined in this file.
    """
    data = read_library(path)
    rules = library_rules(data)
    findings = check_taught(obj, rules, grasp, place)
    errors = [f for f in findings if f.severity == "error"]
    if errors:
        raise TeachRejected(errors)
    entry = next(
        (e for e in data.get("objects", []) if isinstance(e, dict) and e.get("name") == obj.name),
        None,
    )
    if entry is None:
        raise ValueError(f"{path}: object type {obj.name!r} is not defined in this file")
    if grasp is not None:
        entry["grasp"] = _dump(grasp)
    if place is not None:
        target, params = place
        entry.setdefault("place_on", {})[target] = _dump(params)
    entry["provenance"] = _dump(provenance)
    write_validated(path, json.dumps(data, indent=2) + "\n")
    return findings


def write_validated(path: Path, text: str) -> None:
    """Write ``text`` over ``path`` atomically, only if it validates as the same kind of file."""

    def same_kind(tmp: Path) -> None:
        bad = [d for r in validate_paths([tmp]) for d in r.diagnostics if d.severity == "error"]
        if bad:
            raise TeachRejected([Finding("error", d.code, d.message, d.pointer) for d in bad])

    write_atomic(path, text, check=same_kind)
