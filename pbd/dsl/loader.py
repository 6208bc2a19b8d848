"""Reading files into typed models, with every error of a file located at once.

Schema errors come from pydantic; each is mapped back onto the raw JSON to
find its JSON pointer (pydantic's error locations also contain union tags,
which are not part of the document) and from there its line and column.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from pathlib import Path
from types import UnionType
from typing import Annotated, Any, Union, get_args, get_origin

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
    _check_schema_path(loaded)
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
            _report_schema_error(loaded, error, getattr(model_cls, "step_types", ()), model_cls)
    return loaded


def _check_schema_path(loaded: LoadedFile) -> None:
    """Warn when a relative ``$schema`` does not resolve from the file's folder: the
    editor then finds no schema and completes nothing (a copied example's path)."""
    ref = loaded.raw.get("$schema") if isinstance(loaded.raw, dict) else None
    if not isinstance(ref, str) or "://" in ref or not ref:
        return
    if not (loaded.path.parent / ref).is_file():
        loaded.diag(
            "warning",
            "schema-path",
            f"$schema {ref!r} does not resolve from this file's folder, so editors find no "
            "schema: point it at one (pbd schema --out DIR writes them; pbd new writes "
            "files whose $schema resolves)",
            "/$schema",
        )


def _report_schema_error(
    loaded: LoadedFile, error: dict, step_types: tuple[str, ...], model: type | None = None
) -> None:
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
    if etype in ("too_short", "too_long"):
        ctx = error.get("ctx", {})
        n = ctx.get("min_length") if etype == "too_short" else ctx.get("max_length")
        side = "at least" if etype == "too_short" else "at most"
        count = ctx.get("actual_length")
        found_items = "none" if not count else f"{count}"
        loaded.diag("error", "value", f"expected {side} {n} item(s), found {found_items}", pointer)
        return
    if etype in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        allowed = _allowed_range(model, error["loc"])
        if allowed:
            loaded.diag("error", "value", f"expected a number {allowed}, found {found}", pointer)
            return
    message = error["msg"]
    if message.startswith("Value error, "):
        message = message[len("Value error, ") :]
        code = "quaternion" if "quaternion" in message else "value"
        loaded.diag("error", code, message, pointer)
        return
    code = "type" if etype.endswith("_type") or etype.endswith("_parsing") else "value"
    loaded.diag("error", code, f"expected {_expected(message)}, found {found}", pointer)


def _allowed_range(model: type | None, loc: tuple) -> str:
    """The bounds of the field at ``loc`` in words (``at least 0 and at most 1``), or
    ``""`` when the field cannot be found (pydantic's own message is used then)."""
    info = _field_at(model, loc) if model is not None else None
    if info is None:
        return ""
    low = high = ""
    for bound in info.metadata:
        if getattr(bound, "ge", None) is not None:
            low = f"at least {bound.ge:g}"
        elif getattr(bound, "gt", None) is not None:
            low = f"above {bound.gt:g}"
        if getattr(bound, "le", None) is not None:
            high = f"at most {bound.le:g}"
        elif getattr(bound, "lt", None) is not None:
            high = f"below {bound.lt:g}"
    return " and ".join(b for b in (low, high) if b)


def _field_at(model: type, loc: tuple) -> Any:
    """The pydantic ``FieldInfo`` at a validation error's location, or None: through
    nested models, lists, dicts, optional values and unions (a member is picked by the
    tag or class name the location names, or by having the next field)."""
    from pydantic import BaseModel

    annotation: Any = model
    info = None
    for part in loc:
        annotation = _unwrap(annotation)
        members = _union_members(annotation)
        if members:
            named = [m for m in members if _tag_of(m) == part or getattr(m, "__name__", "") == part]
            if named:  # the member's tag or class name is a location step of its own
                annotation = named[0]
                continue
            chosen = [
                m for m in members
                if isinstance(m, type) and issubclass(m, BaseModel) and part in m.model_fields
            ]  # fmt: skip
            if not chosen:
                return None
            annotation = chosen[0]
            annotation = _unwrap(annotation)
        if isinstance(annotation, type) and issubclass(annotation, BaseModel):
            if not isinstance(part, str) or part not in annotation.model_fields:
                return None
            info = annotation.model_fields[part]
            annotation = info.annotation
        elif isinstance(part, int) and get_origin(annotation) in (list, tuple):
            annotation, info = get_args(annotation)[0], None
        elif isinstance(part, str) and get_origin(annotation) is dict:
            annotation, info = get_args(annotation)[1], None
        else:
            return None
    return info


def _unwrap(annotation: Any) -> Any:
    """``Annotated[X, ...]`` -> ``X``; ``X | None`` -> ``X``."""
    while get_origin(annotation) is Annotated:
        annotation = get_args(annotation)[0]
    members = _union_members(annotation)
    if members and len([m for m in members if m is not type(None)]) == 1:
        return next(m for m in members if m is not type(None))
    return annotation


def _union_members(annotation: Any) -> tuple:
    if get_origin(annotation) in (Union, UnionType):
        return tuple(_unwrap(m) for m in get_args(annotation) if m is not type(None))
    return ()


def _tag_of(member: Any) -> object:
    """A tagged union member's tag (its ``type`` literal), else None."""
    fields = getattr(member, "model_fields", {})
    literal = fields.get("type")
    if literal is None:
        return None
    args = get_args(literal.annotation)
    return args[0] if len(args) == 1 else None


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
