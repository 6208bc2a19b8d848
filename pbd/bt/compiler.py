"""Task model -> py_trees tree whose leaves are the parameterized primitives.

Every node carries the JSON pointer and source line of the step it came
from, so a failure reads ``step Grasp wafer_tray#2 (/steps/3): ...``, or with the
step's own name ``step pick the tray (/steps/3): ...``. Steps of an included task
carry that file's name in their pointer. What node a step becomes is its kind's
behaviour (:mod:`pbd.bt.behaviours`): the compiler knows no step type by name.
"""

from __future__ import annotations

import py_trees

from pbd.bt.behaviours import NodeSpec, resolve
from pbd.bt.context import RunContext
from pbd.bt.primitives.base import Primitive
from pbd.dsl.diagnostics import pointer_join
from pbd.dsl.step_registry import StepRegistry
from pbd.dsl.steps import builtin_steps
from pbd.dsl.workspace import ResolvedTask


def default_label(step, steps: StepRegistry | None = None) -> str:
    """``Grasp wafer_tray#2``, ``Move home``, ``ForEach wafer_tray as $tray``...

    The step's ``name`` when it has one, else its type and its kind's detail
    (``steps``: the registry the step was read with; the built-in one by default).
    """
    return (steps or builtin_steps()).label(step)


def step_title(label: str, pointer: str) -> str:
    """How a person reads which step: its label (its ``name`` when it has one), then where
    it is in the file (``pick the tray (/steps/3)``)."""
    return f"{label} ({pointer})" if pointer else label


class Compiler:
    """Builds the behaviour tree of one resolved task for one run context."""

    def __init__(self, ctx: RunContext | None) -> None:
        """``ctx`` None builds a tree for display only (``pbd compile``): it cannot run."""
        self.ctx = ctx
        self.primitives: list[Primitive] = []

    def compile(self, task: ResolvedTask) -> py_trees.behaviour.Behaviour:
        children = self.steps(task, task.task.steps, "/steps", "")
        return py_trees.composites.Sequence(name=task.task.name, memory=True, children=children)

    def steps(self, rt: ResolvedTask, steps, base: str, prefix: str) -> list:
        """The nodes of a list of steps at ``base`` (``prefix``: an included file's name)."""
        return [self.node(rt, step, pointer_join(base, i), prefix) for i, step in enumerate(steps)]

    def node(self, rt: ResolvedTask, step, pointer: str, prefix: str):
        label = default_label(step, rt.steps)
        behaviour = resolve(rt.steps.of(step))
        if isinstance(behaviour, type):
            line = rt.file.source.locate(pointer)[0]
            leaf = behaviour(self.ctx, step, prefix + pointer, line, label, task=rt.task)
            self.primitives.append(leaf)
            return leaf
        return behaviour(NodeSpec(self, rt, step, pointer, prefix, label))
