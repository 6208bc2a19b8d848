"""Reading files into typed models, with every error of a file located at once.

Schema errors come from pydantic; each is mapped back onto the raw JSON to
find its JSON pointer (pydantic's error locations also contain union tags,
which are not part of the document) and from there its line and column.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from pbd.dsl.cell import CellFile
from pbd.dsl.diagnostics import Diagnostic, pointer_join
from pbd.dsl.files import ObjectLibrary, TaskFile
from pbd.dsl.jsonsource import JsonSyntaxError, SourceMap, parse_json
from pbd.dsl.step_registry import StepRegistry

FILE_KINDS: dict[str, type[BaseModel]] = {
    "task": TaskFile,
    "objects": ObjectLibrary,
    "cell": CellFile,
}
"""The file kinds with the built-in step types (see :func:`file_kinds` for a registry's)."""


def file_kinds(steps: StepRegistry) -> dict[str, type[BaseModel]]:
    """The file kinds whose task model accepts the step types of ``steps``."""
    return {**FILE_KINDS, "task": steps.models.task_file}


@dataclass(eq=False)
class LoadedFile:
    """One file as read: its model when the schema accepts it, and what was found."""

    path: Path
    display: str
    kind: str | None = None
    raw: Any = None
    source: SourceMap = field(default_factory=SourceMap)
    model: BaseModel | None = None
    diagnostics: list[Diagnostic] = field(default_factory=list)

    def diag(self, severity: str, code: str, message: str, pointer: str = "") -> Diagnostic:
        """Record a diagnostic at ``pointer`` of this file and return it."""
        line, column = self.source.locate(pointer)
        d = Diagnostic(severity, code, message, self.display, pointer, line, column)  # type: ignore[arg-type]
        self.diagnostics.append(d)
        return d


def infer_kind(raw: Any, registry: dict[str, type[BaseModel]]) -> str | None:
    """The file's kind: its ``kind`` field, else guessed from its keys."""
    if not isinstance(raw, dict):
        return None
    kind = raw.get("kind")
    if isinstance(kind, str) and kind in registry:
        return kind
    if "robot" in raw and "cell" in registry:
        return "cell"
    if "steps" in raw or "name" in raw:
        return "task"
    return "objects"


def read_file(path: Path, display: str | None = None, registry: dict | None = None) -> LoadedFile:
    """Read, parse and schema-check one file. Never raises for bad content."""
    registry = registry or FILE_KINDS
    loaded = LoadedFile(path=path, display=display or str(path))
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        loaded.diag("error", "encoding", f"file is not UTF-8 text: {exc.reason}")
        return loaded
    except OSError as exc:
        loaded.diag("error", "read", f"cannot read the file: {exc.strerror or exc}")
        return loaded
    try:
        loaded.raw, loaded.source = parse_json(text)
    except JsonSyntaxError as exc:
        loaded.diagnostics.append(
            Diagnostic(
                "error", "json-syntax", exc.message, loaded.display, "", exc.line, exc.column
            )
        )
        return loaded
    for pointer in loaded.source.duplicate_keys:
        loaded.diag("warning", "duplicate-key", "key appears twice; the last one wins", pointer)
    if not isinstance(loaded.raw, dict):
        loaded.diag("error", "type", f"expected a JSON object, found {_type_name(loaded.raw)}")
        return loaded
    kind_value = loaded.raw.get("kind")
    if kind_value is not None and not (isinstance(kind_value, str) and kind_value in registry):
        kinds = ", ".join(sorted(registry))
        loaded.diag(
            "error",
            "value",
            f"expected kind one of {kinds}, found {_describe(kind_value)}",
            "/kind",
        )
        return loaded
    loaded.kind = infer_kind(loaded.raw, registry)
    model_cls = registry[loaded.kind]
    try:
        loaded.model = model_cls.model_validate(loaded.raw)
    except ValidationError as exc:
        for error in exc.errors(include_url=False):
            _report_schema_error(loaded, error, getattr(model_cls, "step_types", ()))
    return loaded


def _report_schema_error(loaded: LoadedFile, error: dict, step_types: tuple[str, ...]) -> None:
    etype = error["type"]
    pointer, node, parent = _pointer_of(loaded.raw, error["loc"], etype == "missing")
    found = _describe(error.get("input"))
    if etype == "missing":
        name = error["loc"][-1]
        loaded.diag("error", "missing-field", f"missing required field {name!r}", pointer)
        return
    if etype == "extra_forbidden":
        name = str(error["loc"][-1])
        hint = ""
        if isinstance(parent, dict):
            close = difflib.get_close_matches(name, _allowed_keys(parent), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
        loaded.diag("error", "unknown-field", f"unknown field {name!r}{hint}", pointer)
        return
    tags = str(error.get("ctx", {}).get("expected_tags", ""))
    if etype == "union_tag_invalid" and tags and not any(f"'{t}'" in tags for t in step_types):
        tag = node.get("type") if isinstance(node, dict) else None  # a shape's, not a step's
        message = f"unknown type {tag!r}: expected one of {tags}"
        loaded.diag("error", "value", message, pointer_join(pointer, "type"))
        return
    if etype in ("union_tag_not_found", "union_tag_invalid"):
        expected = ", ".join(step_types)
        tag = node.get("type") if isinstance(node, dict) else None
        if tag is None:
            message = f"missing field 'type': expected one of {expected}"
        else:
            message = f"unknown step type {tag!r}: expected one of {expected}"
            close = difflib.get_close_matches(str(tag), step_types, n=1)
            if close:
                message += f" (did you mean {close[0]!r}?)"
            pointer = pointer_join(pointer, "type")
        loaded.diag("error", "step-type", message, pointer)
        return
    message = error["msg"]
    if message.startswith("Value error, "):
        message = message[len("Value error, ") :]
        code = "quaternion" if "quaternion" in message else "value"
        loaded.diag("error", code, message, pointer)
        return
    code = "type" if etype.endswith("_type") or etype.endswith("_parsing") else "value"
    loaded.diag("error", code, f"expected {_expected(message)}, found {found}", pointer)


def _pointer_of(raw: Any, loc: tuple, missing: bool = False) -> tuple[str, Any, Any]:
    """Follow a pydantic location through the raw document, skipping union tags.

    Only a missing field's pointer ends in a key the document lacks; any other
    trailing part that is not in the document is a union tag.
    """
    pointer, node, parent = "", raw, None
    for part in loc:
        if _has_child(node, part):
            parent, node = node, node[part]
            pointer = pointer_join(pointer, part)
        elif missing and isinstance(node, dict) and isinstance(part, str) and part == loc[-1]:
            pointer = pointer_join(pointer, part)
            parent, node = node, None
    return pointer, node, parent


def _has_child(node: Any, part: object) -> bool:
    if isinstance(node, dict):
        return isinstance(part, str) and part in node
    return isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node)


def _allowed_keys(parent: dict) -> list[str]:
    """Known field names across the language, for "did you mean" hints."""
    from pbd.dsl.schema import all_field_names

    return all_field_names()


def _expected(message: str) -> str:
    text = message[0].lower() + message[1:] if message else message
    for prefix in ("input should be ", "value should be "):
        if text.startswith(prefix):
            return text[len(prefix) :]
    return text


def _type_name(value: Any) -> str:
    return {
        dict: "an object",
        list: "an array",
        str: "a string",
        bool: "a boolean",
        int: "an integer",
        float: "a number",
        type(None): "null",
    }.get(type(value), type(value).__name__)


def _describe(value: Any) -> str:
    if isinstance(value, (dict, list)):
        return _type_name(value)
    text = repr(value) if not isinstance(value, bool) else str(value).lower()
    if value is None:
        text = "null"
    return text if len(text) <= 40 else text[:37] + "..."
