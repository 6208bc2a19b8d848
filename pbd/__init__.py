"""pbd: a cobot programming-by-demonstration engine.

Teach object-specific primitives by demonstration, compose them into JSON
tasks, validate them, dry-run them on a simulated cell and run them on a real
one. See ``docs/`` for the task language, control, perception and devices.

The integrator's API is here at the top (``docs/embedding.md``), loaded on first use:
``import pbd`` costs nothing until ``pbd.Engine`` is asked for, so a tool that only
validates never loads the robot's, the camera's or the viewer's stack.

    engine = pbd.Engine.load(Path("task.json"), Path("cell.json"))
    reports = pbd.validate_paths([Path("task.json")])
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

_EXPORTS = {
    "Engine": "pbd.bt.engine",
    "RunReport": "pbd.bt.engine",
    "load_cell": "pbd.bt.engine",
    "Event": "pbd.bt.context",
    "load_task": "pbd.dsl.validate",
    "validate_paths": "pbd.dsl.validate",
    "InvalidFiles": "pbd.dsl.validate",
    "FileReport": "pbd.dsl.validate",
    "Diagnostic": "pbd.dsl.diagnostics",
    "Command": "pbd.operator",
    "OperatorRequest": "pbd.operator",
    "RunState": "pbd.operator",
}
"""Name -> the module that defines it."""

__all__ = [  # noqa: RUF022 - in the order of _EXPORTS
    "__version__",
    "Engine",
    "RunReport",
    "load_cell",
    "Event",
    "load_task",
    "validate_paths",
    "InvalidFiles",
    "FileReport",
    "Diagnostic",
    "Command",
    "OperatorRequest",
    "RunState",
]

if TYPE_CHECKING:
    from pbd.bt.context import Event
    from pbd.bt.engine import Engine, RunReport, load_cell
    from pbd.dsl.diagnostics import Diagnostic
    from pbd.dsl.validate import FileReport, InvalidFiles, load_task, validate_paths
    from pbd.operator import Command, OperatorRequest, RunState


def __getattr__(name: str) -> Any:
    """``pbd.Engine`` and the rest of the front door, imported when first asked for."""
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'pbd' has no attribute {name!r}")
    value = getattr(import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS])
