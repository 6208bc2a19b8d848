"""A stable text rendering of a compiled tree, with each node's source pointer."""

from __future__ import annotations

from dataclasses import dataclass

import py_trees

from pbd.bt.composites import ForEach, RetryWithEvents

_SYMBOLS = (
    (ForEach, "[for-each]"),
    (RetryWithEvents, "[retry]"),
    (py_trees.decorators.Repeat, "[repeat]"),
    (py_trees.composites.Selector, "[fallback]"),
    (py_trees.composites.Sequence, "[sequence]"),
)


def _kind(node: py_trees.behaviour.Behaviour) -> str:
    for cls, symbol in _SYMBOLS:
        if isinstance(node, cls):
            return symbol
    return f"<{getattr(node, 'kind', type(node).__name__)}>"


def render_tree(root: py_trees.behaviour.Behaviour, *, status: bool = False) -> str:
    """One line per node: indentation, kind, label, ``@pointer`` (and status if asked)."""
    lines: list[str] = []

    def walk(node, depth: int) -> None:
        pointer = getattr(node, "pointer", "")
        where = f"  @{pointer}" if pointer else ""
        state = f"  [{node.status.value}]" if status else ""
        lines.append(f"{'    ' * depth}{_kind(node)} {node.name}{where}{state}")
        for child in node.children:
            walk(child, depth + 1)

    walk(root, 0)
    return "\n".join(lines)


@dataclass(frozen=True)
class TreeRow:
    """One node of a tree as a live view draws it."""

    depth: int
    kind: str
    """``[sequence]``, ``<Move>``, … (as :func:`render_tree` writes it)."""
    label: str
    pointer: str
    status: str
    """py_trees' status: ``INVALID`` (not run yet), ``RUNNING``, ``SUCCESS``, ``FAILURE``."""


def tree_rows(root: py_trees.behaviour.Behaviour) -> list[TreeRow]:
    """Every node, depth first, with its current status."""
    rows: list[TreeRow] = []

    def walk(node, depth: int) -> None:
        rows.append(TreeRow(depth, _kind(node), node.name, getattr(node, "pointer", ""),
                            node.status.value))  # fmt: skip
        for child in node.children:
            walk(child, depth + 1)

    walk(root, 0)
    return rows
