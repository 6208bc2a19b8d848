"""Composites py_trees lacks or that the engine must observe (for-each, an
event-emitting retry), and the builders of the composite step kinds."""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING

import numpy as np
import py_trees
from py_trees.common import Status

from pbd.bt.context import RunContext

if TYPE_CHECKING:
    from pbd.bt.behaviours import NodeSpec


class RetryWithEvents(py_trees.decorators.Retry):
    """py_trees' Retry that tells observers about each new attempt."""

    def __init__(self, ctx: RunContext, name: str, child, count: int, pointer: str) -> None:
        super().__init__(name=name, child=child, num_failures=count)
        self.ctx = ctx
        self.pointer = pointer

    def update(self) -> Status:
        status = super().update()
        if self.decorated.status is Status.FAILURE and status is Status.RUNNING:
            self.ctx.emit("step_retried", self.pointer, self.name,
                          f"attempt {self.failures + 1} of {self.num_failures}")  # fmt: skip
        return status


class ForEach(py_trees.decorators.Decorator):
    """Run the child once per instance of an object type, binding ``$var`` to it.

    The instances are those in the scene memory when the ForEach starts (not
    held), ordered by tag id or by distance from the TCP.
    """

    def __init__(
        self, ctx: RunContext, name: str, child, object_type: str, var: str, order: str,
        pointer: str,
    ) -> None:  # fmt: skip
        super().__init__(name=name, child=child)
        self.ctx = ctx
        self.object_type = object_type
        self.var = var
        self.order = order
        self.pointer = pointer
        self.instances: list[str] = []
        self.index = 0

    def select(self) -> list[str]:
        found = [e for e in self.ctx.memory.instances(self.object_type) if not e.held]
        if self.order == "nearest":
            tcp = self.ctx.cell.arm.tcp_pose()[:3, 3]
            found.sort(key=lambda e: float(np.linalg.norm(e.pose[:3, 3] - tcp)))
        else:
            found.sort(key=lambda e: int(e.instance_id.rsplit("#", 1)[-1]))
        return [e.instance_id for e in found]

    def _bind(self) -> None:
        self.ctx.bindings[self.var] = self.instances[self.index]
        self.feedback_message = f"${self.var} = {self.instances[self.index]} " \
                                f"({self.index + 1} of {len(self.instances)})"  # fmt: skip

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        if self.status is not Status.RUNNING:
            self.instances, self.index = self.select(), 0
            if not self.instances:
                self.feedback_message = f"no {self.object_type} in the scene memory"
                self.stop(Status.SUCCESS)
                yield self
                return
            self._bind()
        yield from self.decorated.tick()
        child = self.decorated.status
        if child is Status.SUCCESS:
            self.index += 1
            if self.index < len(self.instances):
                self._bind()
                self.status = Status.RUNNING
            else:
                self.stop(Status.SUCCESS)
        elif child is Status.FAILURE:
            self.stop(Status.FAILURE)
        else:
            self.status = Status.RUNNING
        yield self

    def update(self) -> Status:
        return self.status

    def terminate(self, new_status: Status) -> None:
        if new_status is not Status.RUNNING:
            self.ctx.bindings.pop(self.var, None)


# -- builders of the composite step kinds (named by pbd.dsl.steps) ------------------


def build_sequence(node: NodeSpec) -> py_trees.behaviour.Behaviour:
    return node.sequence(node.label, node.children("steps"))


def build_fallback(node: NodeSpec) -> py_trees.behaviour.Behaviour:
    children = node.children("alternatives")
    return node.tag(py_trees.composites.Selector(node.label, memory=True, children=children))


def build_retry(node: NodeSpec) -> py_trees.behaviour.Behaviour:
    body = node.sequence(node.label + " body", node.children("steps"))
    return node.tag(RetryWithEvents(node.ctx, node.label, body, node.step.count, node.shown))


def build_repeat(node: NodeSpec) -> py_trees.behaviour.Behaviour:
    body = node.sequence(node.label + " body", node.children("steps"))
    return node.tag(py_trees.decorators.Repeat(node.label, body, node.step.count))


def build_for_each(node: NodeSpec) -> py_trees.behaviour.Behaviour:
    step = node.step
    body = node.sequence(node.label + " body", node.children("steps"))
    return node.tag(
        ForEach(node.ctx, node.label, body, step.object, step.as_, step.order, node.shown)
    )


def build_include(node: NodeSpec) -> py_trees.behaviour.Behaviour:
    """The included task's steps, their pointers prefixed with its file name."""
    sub = node.rt.includes[node.pointer]
    children = node.compiler.steps(sub, sub.task.steps, "/steps", f"{node.step.task}#")
    return node.sequence(node.label, children)
