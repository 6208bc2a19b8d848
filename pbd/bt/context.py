"""What every behaviour of a run shares: the cell, the scene memory, the task's
objects, the for-each bindings, the clock and the event stream.

One ``RunContext`` per run, passed to the behaviours when the tree is built:
no global blackboard, so two engines can run side by side in one process.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

from pbd.bt.clearance_guard import ClearanceGuard
from pbd.bt.motion_guard import MotionGuard
from pbd.cell.interfaces import Cell
from pbd.cell.perception import CellPerception
from pbd.dsl.objects import ObjectType
from pbd.geometry import Matrix
from pbd.operator import OperatorRequest, Question
from pbd.perception.scene_memory import ObjectEstimate, ObjectObservation, SceneMemory, nearest

EventKind = Literal[
    "run_started", "step_started", "step_succeeded", "step_failed", "step_retried",
    "step_interrupted", "paused", "resumed", "stopped", "run_finished", "scene", "placement",
    "operator", "operator_answered",
]  # fmt: skip


@dataclass(frozen=True)
class Event:
    """Something an observer of the run (CLI, HMI, MES bridge) may want to know."""

    kind: EventKind
    time: float
    pointer: str = ""
    label: str = ""
    message: str = ""
    data: dict[str, Any] = field(default_factory=dict)


@dataclass
class Placement:
    """Where a placed object came to rest against where the task meant it to go.

    ``error_m`` is what the camera saw after the release (it decides the
    step); ``true_error_m`` is the simulator's ground truth, filled in on a
    sim cell only, for the report.
    """

    object: str
    target: str
    error_m: float
    fell: bool
    pointer: str
    error_source: str = "perceived"
    true_error_m: float | None = None
    intended: Matrix | None = field(default=None, repr=False)
    """world_T_object the task meant, from the target's perceived pose."""
    world_T_target: Matrix | None = field(default=None, repr=False)
    target_instance: str | None = None
    time_s: float = 0.0
    """When the placement was checked, cell time since the run started, s."""
    tolerance_m: float | None = None
    """The place's tolerance it was checked against (what it is judged on: ``error_m``)."""

    def report(self) -> dict[str, Any]:
        """The placement as the run report gives it (JSON-ready)."""
        return {
            "object": self.object,
            "target": self.target,
            "pointer": self.pointer,
            "error_m": self.error_m,
            "error_source": self.error_source,
            "true_error_m": self.true_error_m,
            "tolerance_m": self.tolerance_m,
            "fell": self.fell,
            "time_s": self.time_s,
        }


class RunContext:
    """Shared state of one run."""

    def __init__(
        self,
        cell: Cell,
        eyes: CellPerception,
        objects: dict[str, ObjectType],
        memory: SceneMemory,
        emit: Callable[[Event], None],
        wall: Callable[[], float] = time.monotonic,
    ) -> None:
        self.cell = cell
        self.eyes = eyes
        self.objects = objects
        self.memory = memory
        self._emit = emit
        self.bindings: dict[str, str] = {}
        self.stacks: dict[str, str] = {}
        """target instance -> instance on top of its stack."""
        self.placements: list[Placement] = []
        self.confirmations: int = 0
        """``Engine.confirm()`` calls received and not yet consumed (they answer yes)."""
        self.question: Question | None = None
        """The Confirm step waiting for the operator, if one is."""
        self.answer: OperatorRequest | None = None
        """The operator's answer (YES or NO) to ``question``, until the step takes it."""
        self.paused_total = 0.0
        """Seconds spent paused; step timeouts do not count them."""
        self.wall = wall
        """The wall clock: what a person's timeout counts (simulated time may run faster)."""
        self.paused_wall_total = 0.0
        self.paused_wall_since: float | None = None
        self.clearance: ClearanceGuard | None = None
        """The clearance rule every goal is checked against (None: not checked)."""
        self.motion: MotionGuard | None = None
        """What every transfer is checked and planned in (None: transfers are plain goals)."""
        self.configurations: dict[str, Matrix] = {}
        """The cell's named joint configurations (Move looks in its task's own first)."""

    def now(self) -> float:
        return self.cell.clock.now()

    def active_time(self) -> float:
        """Time that counts towards step timeouts (paused time excluded)."""
        return self.cell.clock.now() - self.paused_total

    def active_wall_time(self) -> float:
        """Wall time that counts towards an operator's timeout (paused time excluded)."""
        now = self.wall()
        paused = self.paused_wall_total
        if self.paused_wall_since is not None:
            paused += now - self.paused_wall_since
        return now - paused

    def emit(self, kind: EventKind, pointer: str = "", label: str = "", message: str = "",
             **data: Any) -> None:  # fmt: skip
        self._emit(Event(kind, self.now(), pointer, label, message, data))

    def look(self) -> list[ObjectObservation]:
        """One camera frame into the scene memory (see :meth:`CellPerception.update`)."""
        return self.eyes.update(self.memory, self.now())

    # -- references ---------------------------------------------------------------
    def resolve(self, ref: str) -> tuple[str, str | None]:
        """(object type, instance id or None) of a step's object reference."""
        if ref.startswith("$"):
            instance = self.bindings[ref[1:]]
            return instance.split("#")[0], instance
        type_name, _, tag = ref.partition("#")
        return type_name, (ref if tag else None)

    def estimate(self, ref: str, *, exclude_held: bool = True) -> ObjectEstimate | None:
        """The scene memory's belief about the instance a reference denotes."""
        type_name, instance = self.resolve(ref)
        if instance is not None:
            return self.memory.get(instance)
        candidates = [e for e in self.memory.instances(type_name) if not (exclude_held and e.held)]
        return nearest(candidates, self.cell.arm.tcp_pose()[:3, 3])

    def stack_top(self, instance_id: str) -> str:
        """The instance at the top of the stack standing on ``instance_id``."""
        top = instance_id
        while top in self.stacks:
            top = self.stacks[top]
        return top
