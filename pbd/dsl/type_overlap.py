"""Two definitions of one object type: which one a run uses, said where it happens.

A task's object library and the cell's can both define a type (a library copied and
edited, a type taught into one of them). A run uses the task's definition: the engine
puts the task's types over the cell's, and ``pbd teach`` puts its ``--objects`` library
over the cell's. When the two differ, the other one is silently not used; validating
a task with ``--cell`` warns at the task's definition, naming both files.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from pbd.dsl.cell import CellFile
from pbd.dsl.diagnostics import has_errors
from pbd.dsl.validate import ExtraCheck
from pbd.dsl.workspace import Workspace


def type_overlap_check(task_paths: Iterable[Path], cell_path: Path) -> ExtraCheck:
    """An extra check for :func:`pbd.dsl.validate.validate_paths` (see the module doc)."""
    tasks = list(task_paths)

    def check(ws: Workspace) -> None:
        cell_lf = ws.load(cell_path)
        if not isinstance(cell_lf.model, CellFile) or has_errors(cell_lf.diagnostics):
            return
        cell_types = ws.objects_of(cell_lf)
        warned: set[tuple[Path, str]] = set()
        for path in tasks:
            lf = ws.load(path)
            if has_errors(lf.diagnostics) or lf.kind != "task":
                continue
            for name, odef in ws.objects_of(lf).items():
                other = cell_types.get(name)
                if other is None or other.file is odef.file or other.type == odef.type:
                    continue
                if (odef.file.path, name) in warned:
                    continue
                warned.add((odef.file.path, name))
                odef.file.diag(
                    "warning",
                    "type-defined-twice",
                    f"object type {name!r} is also defined, differently, by the cell's "
                    f"{other.file.display}; a run of this task uses this definition "
                    f"({odef.file.display}), not the cell's",
                    odef.pointer,
                )

    return check
