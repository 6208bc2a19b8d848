"""The tree half of the step registry: what builds each step kind's node.

A :class:`~pbd.dsl.step_registry.StepKind` names its behaviour
(``"pbd.bt.primitives.move:MoveBehaviour"`` or the object itself); the
language never imports it, this module does. A behaviour is either

- a :class:`~pbd.bt.primitives.base.Primitive` subclass, built with the run
  context, the step, its pointer, line, label and task; or
- a builder ``build(node: NodeSpec) -> py_trees.behaviour.Behaviour`` for
  composites, which builds its children through ``node``.
"""

from __future__ import annotations

import functools
import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import py_trees

from pbd.bt.primitives.base import Primitive
from pbd.dsl.step_registry import StepKind, StepRegistry
from pbd.dsl.workspace import ResolvedTask

if TYPE_CHECKING:
    from pbd.bt.compiler import Compiler


class BehaviourError(LookupError):
    """A step kind's behaviour cannot be resolved (the message says which and why)."""


@dataclass
class NodeSpec:
    """One step to build a node for, and the compiler to build its children with."""

    compiler: Compiler
    rt: ResolvedTask
    step: Any
    pointer: str
    """The step's pointer in its own file."""
    prefix: str
    """``task.json#`` for a step of an included task, else empty."""
    label: str

    @property
    def shown(self) -> str:
        """The pointer failures and events show (an included file's name first)."""
        return self.prefix + self.pointer

    @property
    def ctx(self):
        return self.compiler.ctx

    def children(self, field: str) -> list[py_trees.behaviour.Behaviour]:
        """The nodes of the child steps in ``field``."""
        steps = getattr(self.step, field)
        return self.compiler.steps(self.rt, steps, f"{self.pointer}/{field}", self.prefix)

    def sequence(self, name: str, children: list) -> py_trees.behaviour.Behaviour:
        """A memory sequence tagged with this step's pointer."""
        return self.tag(py_trees.composites.Sequence(name, memory=True, children=children))

    def tag(self, node: py_trees.behaviour.Behaviour) -> py_trees.behaviour.Behaviour:
        node.pointer = self.shown
        return node


Builder = Callable[[NodeSpec], py_trees.behaviour.Behaviour]


@functools.cache
def resolve(kind: StepKind) -> type[Primitive] | Builder:
    """The behaviour a kind names, imported when given as ``"module:attribute"``."""
    target = kind.behaviour
    if isinstance(target, str):
        module_name, _, attribute = target.partition(":")
        try:
            target = getattr(importlib.import_module(module_name), attribute)
        except (ImportError, AttributeError) as exc:
            raise BehaviourError(
                f"step type {kind.name!r}: behaviour {kind.behaviour!r} cannot be imported: {exc}"
            ) from exc
    if isinstance(target, type) and issubclass(target, Primitive):
        if target.kind != kind.name:
            raise BehaviourError(
                f"step type {kind.name!r}: its behaviour {target.__name__} is of kind "
                f"{target.kind!r}"
            )
        return target
    if callable(target) and not isinstance(target, type):
        return target
    raise BehaviourError(
        f"step type {kind.name!r}: behaviour {kind.behaviour!r} is neither a Primitive "
        "subclass nor a builder function"
    )


def behaviours(steps: StepRegistry) -> dict[str, type[Primitive] | Builder]:
    """Step type name -> its behaviour, for every kind of ``steps`` (resolving them all)."""
    return {kind.name: resolve(kind) for kind in steps.kinds}
