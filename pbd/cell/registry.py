"""Backends by name: the cell file's ``backend`` picks the builder of its cell.

Backends are found as steps are, by entry point: each package declares its
:class:`Backend` under the ``pbd.backends`` group (pbd's own three in its
``pyproject.toml``), and this module imports none of them: a backend's drivers load
only when a cell file chooses it, and a third party's backend (a UR arm on
``ur_rtde``, say) is a package of its own that passes the conformance suite
(``docs/architecture.md``). Everything else opens a cell here and sees only
:class:`~pbd.cell.interfaces.Cell`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from pbd.cell.interfaces import Cell
from pbd.cell.perturbation import CellPerturbation
from pbd.dsl.cell import CellFile, backend_entry_points, installed_backends
from pbd.dsl.objects import ObjectType

Builder = Callable[[CellFile, dict[str, ObjectType], Path], Cell]
PerturbedBuilder = Callable[[CellFile, dict[str, ObjectType], Path, CellPerturbation], Cell]


@dataclass(frozen=True)
class Backend:
    """What a backend package declares under the ``pbd.backends`` entry point."""

    build: Builder
    """The cell a cell file describes (the file validated, its object types resolved)."""
    build_perturbed: PerturbedBuilder | None = None
    """The same cell with its truth departing from the file as a certification trial drew
    it; None for a real cell (its truth is its own)."""


class BackendError(ValueError):
    """A backend that is not installed, or whose entry point does not load."""


def backend(name: str) -> Backend:
    """The backend of that name, imported now."""
    ep = backend_entry_points().get(name)
    if ep is None:
        raise BackendError(
            f"unknown backend {name!r}; installed: {', '.join(installed_backends())}"
        )
    try:
        found = ep.load()
    except ImportError as exc:
        raise BackendError(f"the {name} backend does not load ({ep.value}): {exc}") from None
    if not isinstance(found, Backend):
        raise BackendError(f"the {name} backend's entry point {ep.value} is not a Backend")
    return found


def open_cell(
    cell: CellFile,
    objects: dict[str, ObjectType],
    base_dir: Path,
    perturbation: CellPerturbation | None = None,
) -> Cell:
    """The cell a cell file describes, built by its backend; a ``perturbation`` (a
    certification trial) needs a backend that simulates it."""
    chosen = backend(cell.backend)
    if perturbation is None:
        return chosen.build(cell, objects, base_dir)
    if chosen.build_perturbed is None:
        raise BackendError(
            f"the {cell.backend} backend cannot simulate perturbations: certify a task on a "
            "simulated cell"
        )
    return chosen.build_perturbed(cell, objects, base_dir, perturbation)


def simulates_perturbations(name: str) -> bool:
    """Whether the backend of that name can run certification trials."""
    return backend(name).build_perturbed is not None
