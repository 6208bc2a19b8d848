"""Reachability on a cell: every taught frame a task will visit has an IK solution.

Run by ``pbd validate TASK --cell CELL``: every step whose kind declares
``reach`` (Grasp, Place) lists the TCP poses it will visit at the poses the
cell's scene gives its objects (every instance a type reference or a for-each
could select, every level of a stack); each must be reachable within the
joint limits. Misses are reported at the step.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from pbd.cell.cell_file import cell_robot
from pbd.cell.robots import reach
from pbd.dsl.cell import CellFile
from pbd.dsl.loader import LoadedFile
from pbd.dsl.objects import ObjectType
from pbd.dsl.step_registry import StepWalker, Visit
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


class _ReachWalk(StepWalker):
    """Asks every step for the TCP poses it will visit and proves each has an IK solution."""

    def __init__(self, ctx: _Reach) -> None:
        self.ctx = ctx

    def visit(self, v: Visit) -> None:
        if v.kind.reach is None:
            return
        for target in v.kind.reach(v.step, _Scene(self.ctx, v.rt), v.scope):
            result = self.ctx.solve(target.world_T_tcp)
            if not result.success:
                _report(v.rt.file, v.at(*target.at), target.what, result)


class _Scene:
    """The cell's scene as a step's ``reach`` sees it, for one task."""

    def __init__(self, ctx: _Reach, rt: ResolvedTask) -> None:
        self.ctx = ctx
        self.rt = rt

    def candidates(self, ref: str, scope: Mapping[str, str]) -> list[tuple[str, np.ndarray]]:
        return self.ctx.candidates(ref, scope)

    def object_type(self, ref: str, scope: Mapping[str, str]) -> ObjectType:
        name = scope[ref[1:]] if ref.startswith("$") else ref.split("#")[0]
        return self.rt.objects[name].type


def reachability_check(task_path: Path, cell_path: Path):
    """An extra check for :func:`pbd.dsl.validate.validate_paths`."""

    def check(ws: Workspace) -> None:
        task_lf, cell_lf = ws.load(task_path), ws.load(cell_path)
        if not isinstance(cell_lf.model, CellFile) or cell_lf.diagnostics:
            return
        rt = ws.resolve_task(task_lf)
        if rt is None or any(d.severity == "error" for d in task_lf.diagnostics):
            return
        _ReachWalk(_Reach(ws, cell_lf)).walk(rt)

    return check
