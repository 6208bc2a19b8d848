"""The task language: typed models of tasks, objects and cells, loading with
exact error locations, semantic checks, and JSON Schema export.

``pbd.dsl`` imports nothing of pbd but the shared ``pbd.geometry``.
"""

from pbd.dsl.diagnostics import Diagnostic
from pbd.dsl.files import ObjectLibrary, TaskFile
from pbd.dsl.step_plugins import installed_steps
from pbd.dsl.step_registry import StepKind, StepRegistry
from pbd.dsl.validate import FileReport, InvalidFiles, load_task, validate_paths
from pbd.dsl.workspace import ResolvedTask, Workspace

__all__ = [
    "Diagnostic",
    "FileReport",
    "InvalidFiles",
    "ObjectLibrary",
    "ResolvedTask",
    "StepKind",
    "StepRegistry",
    "TaskFile",
    "Workspace",
    "installed_steps",
    "load_task",
    "validate_paths",
]
