"""JSON Schema export (draft 2020-12) of every file model."""

from __future__ import annotations

import functools
import json
from pathlib import Path

from pydantic import BaseModel

from pbd.dsl.cell import CellFile
from pbd.dsl.certification import CertificationReport
from pbd.dsl.files import ObjectLibrary, TaskFile
from pbd.dsl.perturbation import PerturbationFile

DRAFT = "https://json-schema.org/draft/2020-12/schema"


def schema_models() -> dict[str, type[BaseModel]]:
    """File name stem -> model, for every schema committed in ``schemas/``."""
    return {
        "task": TaskFile,
        "objects": ObjectLibrary,
        "cell": CellFile,
        "perturbation": PerturbationFile,
        "certification": CertificationReport,
    }


def schema_of(model: type[BaseModel], stem: str) -> dict:
    """The schema of ``model`` with its draft and id stated."""
    body = model.model_json_schema(by_alias=True)
    return {"$schema": DRAFT, "$id": f"{stem}.schema.json", **body}


def render_schemas() -> dict[str, str]:
    """File name -> exact text of every schema file (stable, diff-friendly)."""
    return {
        f"{stem}.schema.json": json.dumps(schema_of(model, stem), indent=2, sort_keys=True) + "\n"
        for stem, model in schema_models().items()
    }


def write_schemas(out_dir: Path) -> list[Path]:
    """Write every schema into ``out_dir`` atomically; return the paths written."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, text in render_schemas().items():
        target = out_dir / name
        tmp = target.with_suffix(".tmp")
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(target)
        written.append(target)
    return written


@functools.cache
def all_field_names() -> list[str]:
    """Every property name any schema knows (for 'did you mean' hints)."""
    names: set[str] = set()

    def walk(node: object) -> None:
        if isinstance(node, dict):
            props = node.get("properties")
            if isinstance(props, dict):
                names.update(props)
            for value in node.values():
                walk(value)
        elif isinstance(node, list):
            for value in node:
                walk(value)

    for stem, model in schema_models().items():
        walk(schema_of(model, stem))
    return sorted(names)
