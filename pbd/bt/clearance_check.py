"""Clearance on a cell: no taught or task frame drives the gripper through something.

Run by ``pbd validate TASK --cell CELL`` next to the reachability check, and
walking the same poses: every Grasp and Place at the poses the cell's scene
gives its objects (every instance a type reference or a for-each could
select, every level of a stack) and every Move to a pose; a primitive with no
rule of its own here is checked at every TCP pose it declares for
reachability (its kind's ``reach``), with the hand as it is. At each pose, and
along the straight segments between a step's poses, the gripper (and what it
holds) must stay clear of the table and of every other scene instance, under
the rules of :mod:`pbd.cell.clearance` (fingers may touch what they grasp, a
placed object may rest on its support). A collision is a ``collision`` error
at the step, naming what hits what and how deep.

What the walk assumes where a task leaves it open: the object held is the
last one grasped and not yet placed (in step order); the fingers are at the
taught opening width before a grasp, at the object's width while holding it,
at the release width while retreating from a place, and wide open (the
gripper's ``max_width``) for a Move with nothing held. Objects stay at their scene
poses (an earlier place does not move them), except the stack a Place
builds, whose lower levels are obstacles and whose top is the support.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pbd import geometry
from pbd.bt.clearance_guard import gripper_geometry, table_obstacle
from pbd.cell.clearance import (
    TABLE,
    Clearance,
    Held,
    Obstacle,
    Query,
    closed_width,
    resting_on,
)
from pbd.dsl import steps as s
from pbd.dsl.cell import CellFile
from pbd.dsl.diagnostics import pointer_join
from pbd.dsl.geometry_types import Pose
from pbd.dsl.loader import LoadedFile
from pbd.dsl.objects import ObjectType
from pbd.dsl.step_registry import StepWalker, Visit
from pbd.dsl.workspace import ResolvedTask, Workspace

CELL_CHECK_CODES = frozenset({"unreachable", "collision", "motion"})
"""Errors of the checks against a cell: they do not stop one another."""


@dataclass(frozen=True)
class Instance:
    """An object of the cell file's scene: its name (TYPE#TAG), type and world pose."""

    name: str
    type: ObjectType
    pose: np.ndarray


@dataclass(frozen=True)
class _Held:
    """What the walk believes is in the hand: an object reference in its scope."""

    ref: str
    scope: dict[str, str]
    type: ObjectType


class SceneLayout:
    """The cell's table and scene instances as obstacles, and the walk's state (read by
    the motion check too, :mod:`pbd.bt.motion_check`)."""

    def __init__(self, ws: Workspace, cell_lf: LoadedFile) -> None:
        cell: CellFile = cell_lf.model  # type: ignore[assignment]
        types = {name: odef.type for name, odef in ws.objects_of(cell_lf).items()}
        self.table = table_obstacle(cell.scene.table)
        self.gripper = gripper_geometry(cell.gripper)
        self.open_width = cell.gripper.max_width
        self.world_T_base = cell.robot.base.matrix()
        self.instances: dict[str, list[Instance]] = {}
        for inst in cell.scene.instances:
            if inst.type in types:
                self.instances.setdefault(inst.type, []).append(
                    Instance(f"{inst.type}#{inst.tag_id}", types[inst.type], inst.pose.matrix())
                )
        self.obstacles = [self.table] + [
            Obstacle.object(i.name, _size(i.type), i.pose) for i in self.all()
        ]
        self.held: _Held | None = None

    def all(self) -> list[Instance]:
        """Every instance of the scene, in the cell file's order by type."""
        return [i for group in self.instances.values() for i in group]

    def find(self, name: str) -> Instance | None:
        return next((i for i in self.all() if i.name == name), None)

    def candidates(self, ref: str, scope: Mapping[str, str]) -> list[Instance]:
        if ref.startswith("$"):
            return self.instances.get(scope.get(ref[1:], ""), [])
        type_name, _, tag = ref.partition("#")
        found = self.instances.get(type_name, [])
        return [c for c in found if c.name == ref] if tag else found

    def support_of(self, inst: Instance) -> str:
        """What an instance rests on in the scene (the table when nothing else fits)."""
        others = [o for o in self.obstacles if o.name != inst.name]
        return resting_on(_size(inst.type), inst.pose, others) or TABLE

    def frame_poses(self, pose: Pose, scope: dict[str, str]) -> list[np.ndarray]:
        """World poses a task pose can stand for (one per candidate object of its frame)."""
        if pose.frame == "world":
            return [pose.matrix()]
        if pose.frame == "base":
            return [self.world_T_base @ pose.matrix()]
        if pose.frame in ("tcp", "flange"):
            return []  # relative to where the arm is then: only the run knows
        return [c.pose @ pose.matrix() for c in self.candidates(pose.frame, scope)]


def _size(otype: ObjectType) -> tuple[float, float, float]:
    d = otype.dimensions
    return (d.x, d.y, d.z)


def _held(inst: Instance, otype: ObjectType) -> tuple[Held, float]:
    """The object in the hand at its taught grasp, and the fingers' width on it."""
    tcp_T_object = geometry.invert(otype.grasp.grasp.matrix())
    return Held(inst.name, _size(otype), tcp_T_object), closed_width(_size(otype), tcp_T_object)


class _Walk(StepWalker):
    """One pass over the task's steps, tracking what the hand holds."""

    def __init__(self, scene: SceneLayout) -> None:
        self.scene = scene

    def query(self, **rules) -> Query:
        return Query(self.scene.obstacles, gripper=self.scene.gripper, **rules)

    def visit(self, v: Visit) -> None:
        step = v.step
        if isinstance(step, s.Grasp):
            self.grasp(v.rt, step, v.pointer, v.scope)
        elif isinstance(step, s.Place):
            self.place(v.rt, step, v.pointer, v.scope)
        elif isinstance(step, s.Move):
            if step.pose is not None or step.to is not None:
                self.move(v.rt, step, v.pointer, v.scope)
        elif v.kind.reach is not None:
            self.frames(v)

    def alternatives(self, rt: ResolvedTask, steps: list, base: str, scope) -> None:
        entry, after = self.scene.held, None
        for j, alternative in enumerate(steps):
            self.scene.held = entry  # each alternative starts from the same hand
            self.step(rt, alternative, pointer_join(base, j), scope)
            after = self.scene.held if j == 0 else after
        self.scene.held = after

    # -- the primitives ---------------------------------------------------------------
    def grasp(self, rt: ResolvedTask, step: s.Grasp, pointer: str, scope) -> None:
        otype = rt.objects[_type_of(step.object, scope)].type
        grasp = otype.grasp
        if grasp is None:
            return
        for inst in self.scene.candidates(step.object, scope):
            pre, at, post = (
                inst.pose @ getattr(grasp, n).matrix() for n in ("pre_grasp", "grasp", "post_grasp")
            )
            held, width = _held(inst, otype)
            opened = self.query(grasping=inst.name)
            carrying = self.query(
                held=held, support=self.scene.support_of(inst), ignore={inst.name}
            )
            w = grasp.gripper.opening_width
            hit = _first_collision(
                [
                    ("pre-grasp", opened.clearance(pre, w)),
                    ("grasp", opened.clearance(at, w)),
                    ("post-grasp", carrying.clearance(post, width)),
                    ("the approach from pre-grasp to grasp", opened.swept(pre, at, w)),
                    ("the retreat from grasp to post-grasp", carrying.swept(at, post, width)),
                ]
            )
            if hit is not None:
                _report(
                    rt.file, pointer_join(pointer, "object"), f"{hit[0]} of {inst.name}", hit[1]
                )
        self.scene.held = _Held(step.object, dict(scope), otype)

    def place(self, rt: ResolvedTask, step: s.Place, pointer: str, scope) -> None:
        otype = rt.objects[_type_of(step.object, scope)].type
        self.scene.held = None
        if otype.grasp is None:
            return
        held = self.scene.candidates(step.object, scope)
        if step.at is not None:
            pose, params = rt.task.poses.get(step.at), otype.place_on.get(TABLE)
            if pose is None or params is None:
                return
            for inst in held:
                for world_T_target in self.scene.frame_poses(pose, scope):
                    where = f"of {inst.name} at {step.at!r}"
                    self.place_at(rt, pointer_join(pointer, "at"), where, inst, otype, params,
                                  world_T_target, TABLE, [])  # fmt: skip
            return
        levels = len(held) if step.stack else 1
        for inst in held:
            for target in self.scene.candidates(step.on, scope):
                base, key, support, stacked = target.pose, target.type.name, target.name, []
                for level in range(max(levels, 1)):
                    params = otype.place_on.get(key)
                    if params is None:
                        break
                    where = f"of {inst.name} on {target.name}" + (
                        f" (stack level {level + 1})" if level else ""
                    )
                    self.place_at(rt, pointer_join(pointer, "on"), where, inst, otype, params,
                                  base, support, stacked)  # fmt: skip
                    base, key = base @ params.place.matrix(), otype.name
                    support = f"the {otype.name} stacked at level {level + 1}"
                    stacked = [*stacked, Obstacle.object(support, _size(otype), base)]

    def place_at(
        self,
        rt: ResolvedTask,
        pointer: str,
        where: str,
        inst: Instance,
        otype: ObjectType,
        params,
        world_T_target: np.ndarray,
        support: str,
        stacked: list[Obstacle],
    ) -> None:
        """Pre-place, place and post-place of one held instance on one target pose."""
        obj_T_tcp = otype.grasp.grasp.matrix()
        pre, at, post = (
            world_T_target @ getattr(params, n).matrix() @ obj_T_tcp
            for n in ("pre_place", "place", "post_place")
        )
        held, width = _held(inst, otype)
        obstacles = [*self.scene.obstacles, *stacked]
        carrying = Query(
            obstacles, gripper=self.scene.gripper, held=held, support=support, ignore={inst.name}
        )
        placed = Obstacle.object(inst.name, _size(otype), world_T_target @ params.place.matrix())
        released = Query(
            [*(o for o in obstacles if o.name != inst.name), placed],
            gripper=self.scene.gripper,
            grasping=inst.name,
        )
        release_width = params.release_width or otype.grasp.gripper.opening_width
        hit = _first_collision(
            [
                ("pre-place", carrying.clearance(pre, width)),
                ("place", carrying.clearance(at, width)),
                ("release at place", released.clearance(at, release_width)),
                ("post-place", released.clearance(post, release_width)),
                ("the approach from pre-place to place", carrying.swept(pre, at, width)),
                ("the retreat from place to post-place", released.swept(at, post, release_width)),
            ]
        )
        if hit is not None:
            _report(rt.file, pointer, f"{hit[0]} {where}", hit[1])

    def move(self, rt: ResolvedTask, step: s.Move, pointer: str, scope) -> None:
        pose, key = (
            (step.pose, "pose") if step.pose is not None else (rt.task.poses.get(step.to), "to")
        )
        if pose is None:
            return
        what = f"move to {step.to!r}" if step.to is not None else "move to the pose"
        for world_T_tcp in self.scene.frame_poses(pose, scope):
            if self.at_pose(rt, pointer_join(pointer, key), what, world_T_tcp):
                return

    def frames(self, v: Visit) -> None:
        """A primitive with no clearance rule here: every TCP pose it declares for
        reachability, with the hand as it is (open, or holding what it holds)."""
        for target in v.kind.reach(v.step, _ReachView(self.scene, v.rt), v.scope):
            self.at_pose(v.rt, v.at(*target.at), target.what, target.world_T_tcp)

    def at_pose(self, rt: ResolvedTask, pointer: str, what: str, world_T_tcp) -> bool:
        """Report the first collision of the hand as it is at ``world_T_tcp``; True if any."""
        held = self.scene.held
        carried = self.scene.candidates(held.ref, held.scope) if held is not None else [None]
        for inst in carried:
            if inst is None:
                c = self.query().clearance(world_T_tcp, self.scene.open_width)
                label = what
            else:
                box, width = _held(inst, held.type)
                c = self.query(held=box, ignore={inst.name}).clearance(world_T_tcp, width)
                label = f"{what} holding {inst.name}"
            if c.collides:
                _report(rt.file, pointer, label, c)
                return True
        return False


class _ReachView:
    """The scene as a step's ``reach`` sees it (instances by reference, the task's types)."""

    def __init__(self, scene: SceneLayout, rt: ResolvedTask) -> None:
        self.scene = scene
        self.rt = rt

    def candidates(self, ref: str, scope) -> list[tuple[str, np.ndarray]]:
        return [(i.name, i.pose) for i in self.scene.candidates(ref, scope)]

    def object_type(self, ref: str, scope) -> ObjectType:
        return self.rt.objects[_type_of(ref, scope)].type


def _first_collision(checks: list[tuple[str, Clearance]]) -> tuple[str, Clearance] | None:
    """The first (label, clearance) that collides: poses are listed before the segments."""
    return next(((label, c) for label, c in checks if c.collides), None)


def _type_of(ref: str, scope: dict) -> str:
    return scope[ref[1:]] if ref.startswith("$") else ref.split("#")[0]


def _report(lf: LoadedFile, pointer: str, what: str, c: Clearance) -> None:
    along = f" ({c.at:.0%} of the way)" if 0.0 < c.at < 1.0 else ""
    message = f"{what}: {c.describe()}{along}"
    if not any(d.message == message and d.pointer == pointer for d in lf.diagnostics):
        lf.diag("error", "collision", message, pointer)  # once, though two tasks include it


def on_cell(task_path: Path, cell_path: Path, walk) -> Callable[[Workspace], None]:
    """An extra check for :func:`pbd.dsl.validate.validate_paths` that runs ``walk(ws,
    cell_lf, rt)`` once the cell file is valid and the task has no errors of its own
    (the cell checks' errors do not stop one another)."""

    def check(ws: Workspace) -> None:
        task_lf, cell_lf = ws.load(task_path), ws.load(cell_path)
        if not isinstance(cell_lf.model, CellFile) or cell_lf.diagnostics:
            return
        rt = ws.resolve_task(task_lf)
        if rt is None or any(
            d.severity == "error" and d.code not in CELL_CHECK_CODES for d in task_lf.diagnostics
        ):
            return
        walk(ws, cell_lf, rt)

    return check


def clearance_check(task_path: Path, cell_path: Path):
    """An extra check for :func:`pbd.dsl.validate.validate_paths`."""
    return on_cell(
        task_path, cell_path, lambda ws, cell_lf, rt: _Walk(SceneLayout(ws, cell_lf)).walk(rt)
    )
