"""A stable text rendering of a compiled tree, with each node's source pointer."""

from __future__ import annotations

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
