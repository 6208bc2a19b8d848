"""Task model -> py_trees tree whose leaves are the parameterized primitives.

Every node carries the JSON pointer and source line of the step it came
from, so a failure reads ``step Grasp wafer_tray#2 (/steps/3): ...``, or with the
step's own name ``step pick the tray (/steps/3): ...``. Steps
of an included task carry that file's name in their pointer.
"""

from __future__ import annotations

import py_trees

from pbd.bt.composites import ForEach, RetryWithEvents
from pbd.bt.context import RunContext
from pbd.bt.primitives.grasp import GraspBehaviour
from pbd.bt.primitives.look_at import LookAtBehaviour
from pbd.bt.primitives.move import MoveBehaviour
from pbd.bt.primitives.perceive import PerceiveBehaviour
from pbd.bt.primitives.place import PlaceBehaviour
from pbd.bt.primitives.wait import ConfirmBehaviour, WaitBehaviour
from pbd.dsl import steps as s
from pbd.dsl.diagnostics import pointer_join
from pbd.dsl.workspace import ResolvedTask

PRIMITIVES = {
    s.Move: MoveBehaviour,
    s.Grasp: GraspBehaviour,
    s.Place: PlaceBehaviour,
    s.LookAt: LookAtBehaviour,
    s.Perceive: PerceiveBehaviour,
    s.Wait: WaitBehaviour,
    s.Confirm: ConfirmBehaviour,
}
NEEDS_TASK = (s.Move, s.Place)


def default_label(step) -> str:
    """``Grasp wafer_tray#2``, ``Move home``, ``ForEach wafer_tray as $tray``..."""
    if step.name:
        return step.name
    kind = step.type
    detail = {
        "Move": lambda: step.configuration or step.to or ("joints" if step.joints else "pose"),
        "Grasp": lambda: step.object,
        "Place": lambda: f"{step.object} {'on ' + step.on if step.on else 'at ' + str(step.at)}",
        "LookAt": lambda: step.object or "point",
        "Perceive": lambda: ", ".join(step.objects) or "all",
        "Wait": lambda: f"{step.duration:g} s",
        "Confirm": lambda: "operator",
        "Retry": lambda: f"x{step.count}",
        "Repeat": lambda: f"x{step.count}",
        "ForEach": lambda: f"{step.object} as ${step.as_}",
        "Include": lambda: step.task,
    }.get(kind, lambda: "")()
    return f"{kind} {detail}".strip()


def step_title(label: str, pointer: str) -> str:
    """How a person reads which step: its label (its ``name`` when it has one), then where
    it is in the file (``pick the tray (/steps/3)``)."""
    return f"{label} ({pointer})" if pointer else label


class Compiler:
    """Builds the behaviour tree of one resolved task for one run context."""

    def __init__(self, ctx: RunContext | None) -> None:
        """``ctx`` None builds a tree for display only (``pbd compile``): it cannot run."""
        self.ctx = ctx
        self.primitives: list = []

    def compile(self, task: ResolvedTask) -> py_trees.behaviour.Behaviour:
        children = self._steps(task, task.task.steps, "/steps", "")
        return py_trees.composites.Sequence(name=task.task.name, memory=True, children=children)

    def _steps(self, rt: ResolvedTask, steps, base: str, prefix: str) -> list:
        return [self.node(rt, step, pointer_join(base, i), prefix) for i, step in enumerate(steps)]

    def node(self, rt: ResolvedTask, step, pointer: str, prefix: str):
        label = default_label(step)
        shown = prefix + pointer
        line = rt.file.source.locate(pointer)[0]
        cls = PRIMITIVES.get(type(step))
        if cls is not None:
            kwargs = {"task": rt.task} if isinstance(step, NEEDS_TASK) else {}
            leaf = cls(self.ctx, step, shown, line, label, **kwargs)
            self.primitives.append(leaf)
            return leaf
        if isinstance(step, s.Sequence):
            return self._seq(label, self._steps(rt, step.steps, pointer + "/steps", prefix), shown)
        if isinstance(step, s.Fallback):
            children = self._steps(rt, step.alternatives, pointer + "/alternatives", prefix)
            return self._tag(
                py_trees.composites.Selector(label, memory=True, children=children), shown
            )
        if isinstance(step, s.Retry):
            body = self._seq(
                label + " body", self._steps(rt, step.steps, pointer + "/steps", prefix), shown
            )
            return self._tag(RetryWithEvents(self.ctx, label, body, step.count, shown), shown)
        if isinstance(step, s.Repeat):
            body = self._seq(
                label + " body", self._steps(rt, step.steps, pointer + "/steps", prefix), shown
            )
            return self._tag(py_trees.decorators.Repeat(label, body, step.count), shown)
        if isinstance(step, s.ForEach):
            body = self._seq(
                label + " body", self._steps(rt, step.steps, pointer + "/steps", prefix), shown
            )
            node = ForEach(self.ctx, label, body, step.object, step.as_, step.order, shown)
            return self._tag(node, shown)
        if isinstance(step, s.Include):
            sub = rt.includes[pointer]
            sub_prefix = f"{step.task}#"
            children = self._steps(sub, sub.task.steps, "/steps", sub_prefix)
            return self._seq(label, children, shown)
        raise TypeError(f"no behaviour for step type {step.type}")

    @staticmethod
    def _tag(node, pointer: str):
        node.pointer = pointer
        return node

    def _seq(self, label: str, children: list, pointer: str):
        return self._tag(
            py_trees.composites.Sequence(label, memory=True, children=children), pointer
        )
