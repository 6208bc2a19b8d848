"""Step types from other packages: the ``pbd.steps`` entry point group.

An integrator ships a primitive (say ``Screw``) in their own package without
forking pbd: the package declares a :class:`~pbd.dsl.step_registry.StepKind`
and names it in its metadata::

    [project.entry-points."pbd.steps"]
    screw = "acme_screw:SCREW"

Every entry point of the group is loaded when a registry of the installed
step types is asked for; ``pbd validate``, ``pbd compile``, ``pbd run`` and
``pbd schema`` then know the step.
"""

from __future__ import annotations

import functools
import sys
from importlib import metadata

from pbd.dsl.step_registry import DuplicateStep, StepKind, StepRegistry
from pbd.dsl.steps import builtin_steps

ENTRY_POINT_GROUP = "pbd.steps"


class StepPluginError(Exception):
    """A ``pbd.steps`` entry point cannot be used (the message names it and why)."""


def plugin_kinds(
    entry_points: list[metadata.EntryPoint] | None = None,
) -> list[StepKind]:
    """The step kinds the installed packages declare (or ``entry_points``, when given)."""
    found = (
        entry_points
        if entry_points is not None
        else list(metadata.entry_points(group=ENTRY_POINT_GROUP))
    )
    kinds = []
    for ep in sorted(found, key=lambda e: e.name):
        where = f"entry point {ep.name!r} ({ep.value}) of group {ENTRY_POINT_GROUP!r}"
        try:
            kind = ep.load()
        except Exception as exc:  # a third party's import: report any failure, never a traceback
            raise StepPluginError(f"{where} cannot be loaded: {type(exc).__name__}: {exc}") from exc
        if not isinstance(kind, StepKind):
            raise StepPluginError(f"{where} is a {type(kind).__name__}, expected a StepKind")
        kinds.append(kind)
    return kinds


def installed_steps(entry_points: list[metadata.EntryPoint] | None = None) -> StepRegistry:
    """The built-in step types plus every plugin's (those of ``entry_points``, when given)."""
    if entry_points is None:
        return _installed(tuple(sys.path))
    return _with_plugins(entry_points)


@functools.lru_cache(maxsize=8)
def _installed(import_path: tuple[str, ...]) -> StepRegistry:
    """Remembered per import path: reading every installed package's metadata takes
    milliseconds, and a workspace asks for the registry each time it is made."""
    return _with_plugins(None)


def _with_plugins(entry_points: list[metadata.EntryPoint] | None) -> StepRegistry:
    try:
        return builtin_steps().with_kinds(*plugin_kinds(entry_points))
    except DuplicateStep as exc:
        raise StepPluginError(f"a {ENTRY_POINT_GROUP!r} entry point: {exc}") from exc
