"""Every motion of a task, proven on the cell: the whole arm, the gripper and what it holds.

Run by ``pbd validate TASK --cell CELL`` next to the reachability and clearance checks.
It walks the task in order as the run moves: from the cell's home, each Grasp's
transfer to its pre-grasp, approach and retreat, each Place's transfer to its
pre-place, approach and retreat, each Move; a for-each body is walked twice, so the
transfer from one iteration's end to the next one's start is proven too. At the
scene's poses (every candidate instance, every stack level), each motion is solved
as the run solves it (:mod:`pbd.bt.motion_guard`: the same IK seeded at where the arm
is, the same planner and its seeds) and checked in the motion scene
(:mod:`pbd.motion.scene`) at :data:`~pbd.motion.paths.RESOLUTION` rad: transfers as joint
paths, approaches and retreats as straight TCP lines solved in joints.

A motion that collides and cannot be planned is a ``motion`` error at its step,
naming the two bodies and the depth; a transfer the straight joint motion cannot make
but the planner can is listed in :attr:`MotionReport.planned` (``pbd validate`` prints
them). What the walk assumes where a task leaves it open is what the clearance check
assumes (:mod:`pbd.bt.clearance_check`): objects stay at their scene poses, the held
object sits at its taught grasp.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pbd import geometry
from pbd.bt.clearance_check import SceneLayout, on_cell
from pbd.bt.motion_guard import MotionGuard, TransferRefused
from pbd.cell.cell_file import cell_configurations, cell_robot, held_body, object_body
from pbd.dsl import steps as s
from pbd.dsl.cell import CellFile
from pbd.dsl.diagnostics import pointer_join
from pbd.dsl.loader import LoadedFile
from pbd.dsl.objects import ObjectType
from pbd.dsl.step_registry import StepWalker, Visit
from pbd.dsl.workspace import ResolvedTask, Workspace
from pbd.motion.scene import MotionScene

MAX_ENDS = 12
"""Where the arm may be after a step, at most (one per candidate instance and level)."""


@dataclass(frozen=True)
class _End:
    """A configuration the arm may be in after a step, and what it holds there."""

    q: np.ndarray
    held: str | None = None


@dataclass
class MotionReport:
    """What the motion check proved: the transfers it had to plan, by step."""

    planned: list[tuple[str, str, str]] = field(default_factory=list)
    """(file, pointer, what) of each transfer planned around something."""
    motions: int = 0
    """Motions checked."""


def _size(otype: ObjectType) -> tuple[float, float, float]:
    d = otype.dimensions
    return (d.x, d.y, d.z)


class _Walk(StepWalker):
    def __init__(self, ws: Workspace, cell_lf: LoadedFile, report: MotionReport) -> None:
        cell: CellFile = cell_lf.model  # type: ignore[assignment]
        base_dir = cell_lf.path.parent
        self.robot = cell_robot(cell, base_dir)
        types = {name: odef.type for name, odef in ws.objects_of(cell_lf).items()}
        self.guard = MotionGuard.from_cell(cell, base_dir, types, self.robot)
        self.world_T_base = cell.robot.base.matrix()
        self.configurations = cell_configurations(cell, self.robot)
        self.open_width = cell.gripper.max_width
        self.layout = SceneLayout(ws, cell_lf)
        self.ends = [_End(self.robot.home.copy())]
        self.report = report
        self._scenes: dict[tuple, MotionScene] = {}

    def scene(
        self,
        held: str | None,
        width: float,
        *,
        grasping: str | None = None,
        support: str | None = None,
        placed: tuple[str, np.ndarray] | None = None,
    ) -> MotionScene:
        """The motion scene with ``held`` in the hand at its taught grasp."""
        key = (held, round(width, 6), grasping, support, None if placed is None else placed[0])
        found = self._scenes.get(key)
        if found is not None and placed is None:
            return found
        bodies = list(self.guard.static)
        held_box = None
        for inst in self.layout.all():
            if inst.name == held:
                tcp_T_object = geometry.invert(inst.type.grasp.grasp.matrix())
                held_box = held_body(inst.name, _size(inst.type), tcp_T_object)
                continue
            pose = placed[1] if placed is not None and placed[0] == inst.name else inst.pose
            bodies.append(object_body(inst.name, _size(inst.type), pose))
        scene = MotionScene(
            self.guard.collision,
            self.world_T_base,
            bodies,
            width=width,
            held=held_box,
            grasping=grasping,
            support=support,
        )
        if placed is None:
            self._scenes[key] = scene
        return scene

    # -- the motions -----------------------------------------------------------------------
    def transfer(self, lf: LoadedFile, pointer: str, what: str, scene, q0, world_T_tcp):
        """The joints at ``world_T_tcp`` after a proven transfer from ``q0``, or None."""
        self.report.motions += 1
        try:
            done = self.guard.transfer(scene, q0, world_T_tcp)
        except TransferRefused as refused:
            if "not reachable" not in str(refused):  # the reachability check says that
                _error(lf, pointer, f"{what}: {refused}")
            return None
        if done.plan.planned and not any(
            (f, p) == (lf.display, pointer) and m.startswith(f"{what}:")
            for f, p, m in self.report.planned
        ):
            blocked = done.plan.blocked_by.describe() if done.plan.blocked_by else "blocked"
            message = f"{what}: the straight motion is blocked ({blocked}); planned around it"
            self.report.planned.append((lf.display, pointer, message))
        return done.goal.trajectory.end

    def line(self, lf, pointer, what, scene: MotionScene, q0, start, end):
        """The joints at the end of a proven straight TCP line, or None."""
        self.report.motions += 1
        try:
            return self.guard.line(scene, q0, start, end).trajectory.end
        except TransferRefused as refused:
            _error(lf, pointer, f"{what}: {refused}")
            return None

    def motions(
        self, lf: LoadedFile, pointer: str, q: np.ndarray, steps: list
    ) -> np.ndarray | None:
        """The joints after ``steps`` made in turn from ``q``, each (what, scene, start,
        end): a transfer to ``end`` where ``start`` is None, else the straight line from
        ``start``; None at the first that cannot be made (reported)."""
        for what, scene, start, end in steps:
            if start is None:
                q = self.transfer(lf, pointer, what, scene, q, end)
            else:
                q = self.line(lf, pointer, what, scene, q, start, end)
            if q is None:
                return None
        return q

    # -- the walk --------------------------------------------------------------------------
    def step(self, rt: ResolvedTask, step, pointer: str, scope) -> None:
        super().step(rt, step, pointer, scope)
        kind = rt.steps.of(step)
        if kind.binds is not None:  # once more: the next iteration starts where this ends
            inner = {**scope, **kind.binds(step)}
            for child in kind.children:
                self.steps(rt, getattr(step, child.name), pointer_join(pointer, child.name), inner)

    def visit(self, v: Visit) -> None:
        step = v.step
        if isinstance(step, s.Grasp):
            self.grasp(v.rt, step, v.pointer, v.scope)
        elif isinstance(step, s.Place) and step.on is not None:
            self.place(v.rt, step, v.pointer, v.scope)
        elif isinstance(step, s.Move):
            self.move(v.rt, step, v.pointer, v.scope)

    def grasp(self, rt: ResolvedTask, step: s.Grasp, pointer: str, scope) -> None:
        lf, at = rt.file, pointer_join(pointer, "object")
        ends: list[_End] = []
        for inst in self.layout.candidates(step.object, scope):
            grasp = inst.type.grasp
            if grasp is None:
                continue
            pre, grip, post = (
                inst.pose @ getattr(grasp, n).matrix() for n in ("pre_grasp", "grasp", "post_grasp")
            )
            width = grasp.gripper.opening_width
            for end in self.ends:
                if end.held == inst.name:  # already in the hand: the Grasp does nothing
                    ends.append(end)
                    continue
                opened = self.scene(None, width, grasping=inst.name)
                carrying = self.scene(inst.name, width, support=self.layout.support_of(inst))
                q = self.motions(lf, at, end.q, [
                    (f"moving to pre-grasp of {inst.name}", opened, None, pre),
                    (f"the approach to {inst.name}", opened, pre, grip),
                    (f"the retreat with {inst.name}", carrying, grip, post),
                ])  # fmt: skip
                if q is not None:
                    ends.append(_End(q, inst.name))
        self.ends = _few(ends) or self.ends

    def place(self, rt: ResolvedTask, step: s.Place, pointer: str, scope) -> None:
        lf, at = rt.file, pointer_join(pointer, "on")
        ends: list[_End] = []
        for end in self.ends:
            inst = self.layout.find(end.held) if end.held else None
            if inst is None or inst.type.grasp is None:
                ends.append(_End(end.q))
                continue
            obj_T_tcp = inst.type.grasp.grasp.matrix()
            width = inst.type.grasp.gripper.opening_width
            for target in self.layout.candidates(step.on, scope):
                params = inst.type.place_on.get(target.type.name)
                if params is None:
                    continue
                world_T_target = target.pose
                pre, put, post = (
                    world_T_target @ getattr(params, n).matrix() @ obj_T_tcp
                    for n in ("pre_place", "place", "post_place")
                )
                carrying = self.scene(inst.name, width, support=target.name)
                rest = world_T_target @ params.place.matrix()
                release = params.release_width or width
                released = self.scene(None, release, grasping=inst.name, placed=(inst.name, rest))
                q = self.motions(lf, at, end.q, [
                    (f"moving to pre-place of {inst.name} on {target.name}", carrying, None, pre),
                    (f"placing {inst.name}", carrying, pre, put),
                    (f"the retreat from {inst.name}", released, put, post),
                ])  # fmt: skip
                if q is not None:
                    ends.append(_End(q))
        self.ends = _few(ends) or [_End(e.q) for e in self.ends]

    def move(self, rt: ResolvedTask, step: s.Move, pointer: str, scope) -> None:
        lf = rt.file
        ends: list[_End] = []
        for end in self.ends:
            inst = self.layout.find(end.held) if end.held else None
            width = inst.type.grasp.gripper.opening_width if inst else self.open_width
            scene = self.scene(end.held, width)
            if step.configuration is not None or step.joints is not None:
                q_goal = self._joints(rt, step)
                if q_goal is None:
                    return
                self.report.motions += 1
                try:
                    self.guard.transfer_to_joints(scene, end.q, q_goal)
                except TransferRefused as refused:
                    _error(lf, pointer, f"moving to the joints: {refused}")
                    continue
                ends.append(_End(q_goal, end.held))
                continue
            pose = step.pose if step.pose is not None else rt.task.poses.get(step.to)
            if pose is None or pose.frame not in ("world", "base"):
                return  # relative to the arm or an object: the run's clearance guard checks it
            world_T_tcp = (
                pose.matrix() if pose.frame == "world" else self.world_T_base @ pose.matrix()
            )
            key = "pose" if step.pose is not None else "to"
            q = self.transfer(lf, pointer_join(pointer, key), "move", scene, end.q, world_T_tcp)
            if q is not None:
                ends.append(_End(q, end.held))
        self.ends = _few(ends) or self.ends

    def _joints(self, rt: ResolvedTask, step: s.Move) -> np.ndarray | None:
        if step.joints is not None:
            q = np.asarray(step.joints, dtype=float)
        elif step.configuration in rt.task.configurations:
            q = np.asarray(rt.task.configurations[step.configuration].joints, dtype=float)
        elif step.configuration in self.configurations:
            q = self.configurations[step.configuration].copy()
        else:
            return None
        return q if q.shape == (self.robot.nq,) and self.robot.within_limits(q) else None


def _few(ends: list[_End]) -> list[_End]:
    """At most MAX_ENDS distinct ends (the walk would otherwise multiply them per step)."""
    kept: list[_End] = []
    for end in ends:
        if not any(e.held == end.held and np.allclose(e.q, end.q, atol=1e-3) for e in kept):
            kept.append(end)
    return kept[:MAX_ENDS]


def _error(lf: LoadedFile, pointer: str, message: str) -> None:
    if not any(d.message == message and d.pointer == pointer for d in lf.diagnostics):
        lf.diag("error", "motion", message, pointer)


def motion_check(task_path: Path, cell_path: Path, report: MotionReport):
    """An extra check for :func:`pbd.dsl.validate.validate_paths`; fills ``report``."""
    return on_cell(
        task_path, cell_path, lambda ws, cell_lf, rt: _Walk(ws, cell_lf, report).walk(rt)
    )
