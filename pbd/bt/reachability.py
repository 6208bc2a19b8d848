"""Reachability on a cell: every taught frame a task will visit has an IK solution.

Run by ``pbd validate TASK --cell CELL``: for every Grasp and Place, at the
poses the cell's scene gives its objects (every instance a type reference or
a for-each could select, every level of a stack), each pre/at/post TCP pose
must be reachable within the joint limits. Misses are reported at the step.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pbd.cell.registry import cell_robot
from pbd.cell.robots import reach
from pbd.dsl import steps as s
from pbd.dsl.cell import CellFile
from pbd.dsl.diagnostics import pointer_join
from pbd.dsl.loader import LoadedFile
from pbd.dsl.workspace import ResolvedTask, Workspace


class _Reach:
    def __init__(self, ws: Workspace, cell_lf: LoadedFile) -> None:
        cell: CellFile = cell_lf.model  # type: ignore[assignment]
        self.robot = cell_robot(cell, cell_lf.path.parent)
        self.world_T_base = cell.robot.base.matrix()
        self.instances: dict[str, list[tuple[str, np.ndarray]]] = {}
        for inst in cell.scene.instances:
            self.instances.setdefault(inst.type, []).append(
                (f"{inst.type}#{inst.tag_id}", inst.pose.matrix())
            )
        self._cache: dict[bytes, object] = {}

    def candidates(self, ref: str, scope: dict[str, str]) -> list[tuple[str, np.ndarray]]:
        if ref.startswith("$"):
            return self.instances.get(scope.get(ref[1:], ""), [])
        type_name, _, tag = ref.partition("#")
        found = self.instances.get(type_name, [])
        return [c for c in found if c[0] == ref] if tag else found

    def solve(self, world_T_tcp: np.ndarray):
        key = np.round(world_T_tcp, 6).tobytes()
        if key not in self._cache:
            self._cache[key] = reach(self.robot, self.world_T_base, world_T_tcp)
        return self._cache[key]


def _report(lf: LoadedFile, pointer: str, what: str, result) -> None:
    lf.diag(
        "error",
        "unreachable",
        f"{what} is not reachable within the joint limits (best IK misses by "
        f"{result.position_error * 1000:.1f} mm, {np.degrees(result.rotation_error):.1f} deg)",
        pointer,
    )


def _check_steps(ctx: _Reach, rt: ResolvedTask, steps, base: str, scope: dict) -> None:
    for i, step in enumerate(steps):
        pointer = pointer_join(base, i)
        if isinstance(step, s.Grasp):
            _check_grasp(ctx, rt, step, pointer, scope)
        elif isinstance(step, s.Place) and step.on is not None:
            _check_place(ctx, rt, step, pointer, scope)
        elif isinstance(step, s.ForEach):
            _check_steps(ctx, rt, step.steps, pointer + "/steps", {**scope, step.as_: step.object})
        elif isinstance(step, (s.Sequence, s.Retry, s.Repeat)):
            _check_steps(ctx, rt, step.steps, pointer + "/steps", scope)
        elif isinstance(step, s.Fallback):
            _check_steps(ctx, rt, step.alternatives, pointer + "/alternatives", scope)
        elif isinstance(step, s.Include) and pointer in rt.includes:
            sub = rt.includes[pointer]
            _check_steps(ctx, sub, sub.task.steps, "/steps", {})


def _type_of(rt: ResolvedTask, ref: str, scope: dict) -> str:
    return scope[ref[1:]] if ref.startswith("$") else ref.split("#")[0]


def _check_grasp(ctx: _Reach, rt: ResolvedTask, step: s.Grasp, pointer: str, scope) -> None:
    otype = rt.objects[_type_of(rt, step.object, scope)].type
    for instance, world_T_obj in ctx.candidates(step.object, scope):
        for name in ("pre_grasp", "grasp", "post_grasp"):
            result = ctx.solve(world_T_obj @ getattr(otype.grasp, name).matrix())
            if not result.success:
                _report(rt.file, pointer_join(pointer, "object"), f"{name} of {instance}", result)


def _check_place(ctx: _Reach, rt: ResolvedTask, step: s.Place, pointer: str, scope) -> None:
    held = rt.objects[_type_of(rt, step.object, scope)].type
    obj_T_tcp = held.grasp.grasp.matrix()
    levels = len(ctx.candidates(step.object, scope)) if step.stack else 1
    for target, world_T_target in ctx.candidates(step.on, scope):
        base, key = world_T_target, target.split("#")[0]
        for level in range(max(levels, 1)):
            params = held.place_on.get(key)
            if params is None:
                break
            for name in ("pre_place", "place", "post_place"):
                tcp = base @ getattr(params, name).matrix() @ obj_T_tcp
                result = ctx.solve(tcp)
                if not result.success:
                    where = f"{name} on {target}" + (f" (stack level {level + 1})" if level else "")
                    _report(rt.file, pointer_join(pointer, "on"), where, result)
            base, key = base @ params.place.matrix(), held.name


def reachability_check(task_path: Path, cell_path: Path):
    """An extra check for :func:`pbd.dsl.validate.validate_paths`."""

    def check(ws: Workspace) -> None:
        task_lf, cell_lf = ws.load(task_path), ws.load(cell_path)
        if not isinstance(cell_lf.model, CellFile) or cell_lf.diagnostics:
            return
        rt = ws.resolve_task(task_lf)
        if rt is None or any(d.severity == "error" for d in task_lf.diagnostics):
            return
        ctx = _Reach(ws, cell_lf)
        _check_steps(ctx, rt, rt.task.steps, "/steps", {})

    return check
