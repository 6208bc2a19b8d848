"""The engine: load and validate a task and a cell, then run, tick, pause,
resume and stop it, with events for observers and a report at the end.

One tick = one behaviour-tree tick, then one tick period on the cell's clock
(``cell.clock.wait``): the cell's own control loop runs meanwhile, on
simulated time in ``sim`` (as fast as the machine computes; ``realtime``
paces it to the wall clock), on the robot's clock on a real cell. The engine
never steps the cell itself and knows it only through the cell interface.

Operator input (a Confirm's answer, pause, resume, stop, start) comes from the
:class:`~pbd.operator.OperatorInput` objects given to the engine, polled at
the start of every tick on the engine's thread; ``confirm()``, ``pause()``,
``resume()`` and ``stop()`` remain for callers that drive the engine themselves.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import py_trees
from py_trees.common import Status

from pbd.bt.cell_checks import cell_checks
from pbd.bt.clearance_guard import ClearanceGuard
from pbd.bt.compiler import Compiler, step_title
from pbd.bt.context import Event, RunContext
from pbd.bt.joint_checks import require_fitting_joints
from pbd.bt.motion_guard import MotionGuard
from pbd.bt.primitives.base import StepRecord, passing
from pbd.bt.render import TreeRow, tree_rows
from pbd.bt.truth import TruthReport
from pbd.cell.cell_file import cell_configurations, tag_table
from pbd.cell.errors import CellError
from pbd.cell.interfaces import Cell, TrajectoryGoal
from pbd.cell.perception import CellPerception
from pbd.cell.registry import open_cell
from pbd.devices.errors import DeviceError
from pbd.dsl.cell import CellFile
from pbd.dsl.step_registry import StepRegistry
from pbd.dsl.validate import FileReport, InvalidFiles, load_task, validate_paths
from pbd.dsl.workspace import ResolvedTask, Workspace
from pbd.geometry import Matrix
from pbd.operator import (
    AutoYes,
    Command,
    OperatorInput,
    OperatorRequest,
    Question,
    RunState,
)
from pbd.perception.scene_memory import SceneEvent, SceneMemory


@dataclass
class RunReport:
    """The outcome of a run, for people (``summary()``) and machines (``as_json()``)."""

    task: str
    cell: str
    status: str
    success: bool
    sim_time_s: float
    wall_time_s: float
    failure: str = ""
    steps: list[StepRecord] = field(default_factory=list)
    placements: list = field(default_factory=list)

    def as_json(self) -> dict:
        data = asdict(self)
        data["steps"] = [
            {k: v for k, v in asdict(s).items() if k not in ("started",)} for s in self.steps
        ]
        data["time_shares_s"] = self.time_shares()
        data["cycle_times_s"] = [{"object": o, "seconds": t} for o, t in self.cycle_times()]
        return data

    def time_shares(self) -> dict[str, float]:
        """Active time the steps spent moving, on the gripper, looking and waiting, s."""
        shares = dict.fromkeys(("motion", "gripper", "looking", "waiting"), 0.0)
        for step in self.steps:
            for kind, seconds in step.time_s.items():
                shares[kind] = shares.get(kind, 0.0) + seconds
        return shares

    def cycle_times(self) -> list[tuple[str, float]]:
        """(object, seconds) from the run's start or the previous placement to each one."""
        out, last = [], 0.0
        for p in self.placements:
            out.append((p["object"], p["time_s"] - last))
            last = p["time_s"]
        return out

    def worst_placement(self) -> tuple[float, float | None]:
        """(worst perceived error, worst true error or None off the sim), m."""
        perceived = max((p["error_m"] for p in self.placements), default=0.0)
        truths = [p["true_error_m"] for p in self.placements if p["true_error_m"] is not None]
        return perceived, (max(truths) if truths else None)


def load_cell(path: Path) -> tuple[CellFile, dict, list[FileReport]]:
    """Validate a cell file; return it with its object types, or raise InvalidFiles."""
    ws = Workspace()
    reports = validate_paths([path], workspace=ws, extra_checks=[cell_checks(path)])
    if not all(r.valid for r in reports):
        raise InvalidFiles(reports)
    lf = ws.load(path)
    if not isinstance(lf.model, CellFile):
        diag = lf.diag("error", "kind", f"expected a cell file, found a {lf.kind} file")
        raise InvalidFiles([FileReport(lf.display, False, [diag])])
    objects = {name: odef.type for name, odef in ws.objects_of(lf).items()}
    return lf.model, objects, reports


class Engine:
    """Runs one task on one cell."""

    def __init__(
        self,
        task: ResolvedTask,
        cell_file: CellFile,
        cell_objects: dict,
        *,
        cell_dir: Path = Path("."),
        realtime: bool = False,
        auto_confirm: bool = False,
        max_sim_time: float = 3600.0,
        cell: Cell | None = None,
        operators: Sequence[OperatorInput] = (),
        wait_for_start: bool = False,
        wall_clock: Callable[[], float] = time.monotonic,
    ) -> None:
        """``cell``: drive this cell instead of the one the cell file's backend builds
        (an integrator's own backend, a test's); the engine closes it.
        ``operators``: where operator input comes from (``auto_confirm`` adds
        :class:`~pbd.operator.AutoYes`). ``wait_for_start``: stay ``ready`` until an
        operator sends START. ``wall_clock``: what operator timeouts count."""
        self.task = task
        self.cell_file = cell_file
        objects = {**cell_objects, **{n: d.type for n, d in task.objects.items()}}
        self.cell: Cell = cell if cell is not None else open_cell(cell_file, objects, cell_dir)
        self.eyes = CellPerception(self.cell.camera, tag_table(objects))
        self._listeners: list[Callable[[Event], None]] = []
        self.tick_listeners: list[Callable[[Engine], None]] = []
        """Called after every tick that advanced the cell (recorders); must not command it."""
        self.memory = SceneMemory(on_event=self._scene_event)
        self.ctx = RunContext(self.cell, self.eyes, objects, self.memory, self._emit,
                              wall=wall_clock)  # fmt: skip
        self.ctx.configurations = cell_configurations(cell_file, self.cell.robot)
        self.ctx.clearance = ClearanceGuard.from_cell(cell_file, objects)
        if self.cell.robot.urdf is not None:
            self.ctx.motion = MotionGuard.from_cell(cell_file, cell_dir, objects, self.cell.robot)
        if self.cell.truth is not None:
            self.subscribe(TruthReport(self.cell.truth, self.ctx.placements))
        self.compiler = Compiler(self.ctx)
        self.root = self.compiler.compile(task)
        self.tree = py_trees.trees.BehaviourTree(self.root)
        self.tick_period = 1.0 / cell_file.sim.tick_rate_hz
        self.realtime = realtime
        self.operators: list[OperatorInput] = list(operators)
        if auto_confirm:
            self.operators.append(AutoYes())
        self.wait_for_start = wait_for_start
        self.max_sim_time = max_sim_time
        self.status = "ready"
        self._stopped_by = ""
        self._paused_goal = None
        self._over_time = False
        self._wall_start: float | None = None
        self._wall_end: float | None = None
        self._cell_failure = ""

    @classmethod
    def load(
        cls, task_path: Path, cell_path: Path, *, steps: StepRegistry | None = None, **kwargs
    ) -> Engine:
        """Validate both files (raising :class:`InvalidFiles`) and build the engine.

        ``steps``: the step types the task may use (default: the built-in and installed ones).
        """
        task, _ = load_task(task_path, steps=steps)
        cell_file, cell_objects, _ = load_cell(cell_path)
        require_fitting_joints(task_path, cell_path, steps=steps)
        return cls(task, cell_file, cell_objects, cell_dir=cell_path.parent, **kwargs)

    # -- observing ----------------------------------------------------------------
    def subscribe(self, listener: Callable[[Event], None]) -> None:
        """Call ``listener(event)`` on every event of the run."""
        self._listeners.append(listener)

    def _emit(self, event: Event) -> None:
        for listener in self._listeners:
            listener(event)

    def _scene_event(self, event: SceneEvent) -> None:
        self.ctx.emit("scene", "", event.instance_id, event.kind)

    # -- control ------------------------------------------------------------------
    @property
    def finished(self) -> bool:
        return self.status in ("success", "failure", "stopped")

    @property
    def question(self) -> Question | None:
        """The Confirm step waiting for the operator's answer, if one is."""
        return self.ctx.question

    @property
    def waiting_for_operator(self) -> bool:
        """Nothing moves until a person acts (paused, a question open, or waiting for
        START): a loop on a simulated cell may then let wall time pass between ticks."""
        return (
            self.status == "paused"
            or (self.status == "running" and self.ctx.question is not None)
            or (self.status == "ready" and self.wait_for_start)
        )

    def add_operator(self, source: OperatorInput) -> None:
        """Take operator input from ``source`` too (polled every tick)."""
        self.operators.append(source)

    def tick(self) -> str:
        """One tree tick and one tick period of the cell; returns the run status."""
        self._take_operator_input()
        if self.finished:
            return self.status
        if self.status == "ready":
            if self.wait_for_start:
                return self.status
            self.start()
        clock = self.cell.clock
        if self.status == "paused":
            clock.wait(self.tick_period)
            self.ctx.paused_total += self.tick_period
        else:
            try:
                if self.root.status is not Status.SUCCESS:  # done: the arm still arriving
                    self.tree.tick()
                clock.wait(self.tick_period)
            except (CellError, DeviceError) as exc:
                # The cell cannot be trusted to advance: interrupt and hold, no settling.
                self._cell_failure = str(exc)
                self.root.stop(Status.INVALID)
                self.cell.arm.hold()
                self._finish("failure")
                return self.status
            self.memory.update_held(self.cell.arm.tcp_pose(), clock.now())
            if self.root.status is Status.FAILURE:
                self._finish("failure")
            elif self.root.status is Status.SUCCESS:
                if passing(self.ctx) is None:
                    self._finish("success")
                else:
                    self._charge_arrival()
            elif clock.now() > self.max_sim_time:
                self._halt()
                self._over_time = True
                self._finish("failure")
        for listener in self.tick_listeners:
            listener(self)
        if self.realtime and self._wall_start is not None:
            lag = clock.now() - (time.perf_counter() - self._wall_start)
            if lag > 0:
                time.sleep(lag)
        return self.status

    def run(self) -> RunReport:
        """Tick until the task succeeds, fails or is stopped; return the report."""
        while not self.finished:
            self.tick()
        return self.report()

    def start(self) -> None:
        """Begin the run (``tick()`` does it on its own unless ``wait_for_start``)."""
        if self.status == "ready":
            self.status = "running"
            self._wall_start = time.perf_counter()
            self.ctx.emit("run_started", label=self.task.task.name)

    def pause(self, by: str = "") -> None:
        """Hold the arm (decelerating); the running step resumes where it was."""
        if self.status == "running":
            self._paused_goal = self.cell.arm.goal
            self.cell.arm.hold()
            self.status = "paused"
            self.ctx.paused_wall_since = self.ctx.wall()
            self.ctx.emit("paused", message=by)

    def resume(self, by: str = "") -> None:
        """Continue a paused run: the cell's fault recovery first (a real arm that
        faulted while paused accepts no goal until recovered), then the held goal."""
        if self.status == "paused":
            self.cell.recover()
            goal = self._paused_goal
            if isinstance(goal, TrajectoryGoal) and self.ctx.motion is not None:
                goal = self.ctx.motion.resume(goal, self.cell.arm.state().q)
            self.cell.arm.set_goal(goal)
            self.status = "running"
            if self.ctx.paused_wall_since is not None:
                self.ctx.paused_wall_total += self.ctx.wall() - self.ctx.paused_wall_since
                self.ctx.paused_wall_since = None
            self.ctx.emit("resumed", message=by)

    def stop(self, by: str = "") -> None:
        """Interrupt the running step; the arm decelerates and holds. ``by`` names who
        asked (the report's failure says ``stopped by the operator (BY)``)."""
        if self.finished:
            return
        self._stopped_by = by
        self._halt()
        self.ctx.emit("stopped", message=by)
        self._finish("stopped")

    def answer(self, yes: bool, by: str = "engine.answer()") -> bool:
        """Answer the open question (False, and nothing changes, when none is open)."""
        if self.ctx.question is None:
            return False
        self.ctx.answer = OperatorRequest(Command.YES if yes else Command.NO, by)
        return True

    def _take_operator_input(self) -> None:
        """Poll every operator input once and apply what it says."""
        if not self.operators:
            return
        state = RunState(self.status, self.ctx.question)
        for source in self.operators:
            for request in source.poll(state):
                self._apply(request)

    def _apply(self, request: OperatorRequest) -> None:
        command = request.command
        if command is Command.START:
            self.start()
        elif command is Command.PAUSE:
            self.pause(request.by)
        elif command is Command.RESUME:
            self.resume(request.by)
        elif command is Command.STOP:
            self.stop(request.by)
        elif self.ctx.question is not None and self.ctx.answer is None:
            self.ctx.answer = request  # YES or NO; an answer with no question is dropped

    def _halt(self) -> None:
        """Interrupt the running step and let the arm come to rest."""
        self.root.stop(Status.INVALID)
        self.cell.arm.hold()
        clock = self.cell.clock
        settle_until = clock.now() + 2.0
        while not self.cell.arm.at_rest() and clock.now() < settle_until:
            clock.wait(self.tick_period)

    def close(self) -> None:
        """Release the cell's devices (simulator threads, ptys). Idempotent."""
        self.cell.close()

    def __enter__(self) -> Engine:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def confirm(self) -> None:
        """The operator's answer to a Confirm step."""
        self.ctx.confirmations += 1

    def _charge_arrival(self) -> None:
        """The task is done but its last motion still ends (nothing took over from it):
        the tick's time is that motion's, so the step that sent it is charged."""
        last = self.records()[-1]
        last.duration_s += self.tick_period
        last.time_s["motion"] = last.time_s.get("motion", 0.0) + self.tick_period

    def _finish(self, status: str) -> None:
        if self.finished:
            return
        self.status = status
        self._wall_end = time.perf_counter()
        self.ctx.emit("run_finished", label=self.task.task.name, message=status)

    # -- results ------------------------------------------------------------------
    def records(self) -> list[StepRecord]:
        records = [r for leaf in self.compiler.primitives for r in leaf.records]
        return sorted(records, key=lambda r: r.started)

    def failure_message(self) -> str:
        if self._cell_failure:
            running = [r for r in self.records() if r.status == "interrupted"]
            last = running[-1] if running else None
            where = f"step {step_title(last.label, last.pointer)}: " if last else ""
            return f"{where}the cell failed: {self._cell_failure}"
        if self._over_time:
            return f"the run exceeded its simulated-time limit of {self.max_sim_time:g} s"
        failed = [r for r in self.records() if r.status == "failure"]
        if not failed or self.status != "failure":
            if self.status != "stopped":
                return ""
            return (
                f"stopped by the operator ({self._stopped_by})"
                if self._stopped_by
                else ("stopped by request")
            )
        last = failed[-1]
        return f"step {step_title(last.label, last.pointer)}: {last.message}"

    def report(self) -> RunReport:
        wall = 0.0
        if self._wall_start is not None:
            wall = (self._wall_end or time.perf_counter()) - self._wall_start
        return RunReport(
            task=self.task.file.display,
            cell=self.cell_file.name,
            status=self.status,
            success=self.status == "success",
            sim_time_s=round(self.cell.clock.now(), 4),
            wall_time_s=round(wall, 4),
            failure=self.failure_message(),
            steps=self.records(),
            placements=[p.report() for p in self.ctx.placements],
        )

    def tree_rows(self) -> list[TreeRow]:
        """Every node of the tree with its status now (for a live tree view)."""
        return tree_rows(self.root)

    def target_frames(self) -> dict[str, Matrix]:
        """The world poses the running steps aim at, by taught frame name (``grasp``,
        ``object``, ``place``, ...; :attr:`Primitive.targets`)."""
        frames: dict[str, Matrix] = {}
        for leaf in self.compiler.primitives:
            if leaf.status is Status.RUNNING:
                frames.update(leaf.targets())
        return frames

    def ascii_tree(self) -> str:
        return py_trees.display.unicode_tree(self.root, show_status=True)
