"""JSON Schema export (draft 2020-12) of every file model."""

from __future__ import annotations

import json

from pydantic import BaseModel

from pbd.dsl.cell import CellFile
from pbd.dsl.certification import CertificationReport
from pbd.dsl.files import ObjectLibrary
from pbd.dsl.perturbation import PerturbationFile
from pbd.dsl.step_plugins import installed_steps

DRAFT = "https://json-schema.org/draft/2020-12/schema"


def schema_models() -> dict[str, type[BaseModel]]:
    """File name stem -> model, for every schema committed in ``schemas/``.

    The task schema knows the installed plugins' step types too (editor completion
    for them); pbd's own ``schemas/`` are written without plugins.
    """
    return {
        "task": installed_steps().models.task_file,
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
