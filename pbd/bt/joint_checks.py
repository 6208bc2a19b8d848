"""Joint vectors and named configurations against the cell's robot.

Run by ``pbd validate TASK --cell CELL`` and before ``pbd run``: a joint vector
written for one arm (a Panda's 7 values) must not reach another (a 6-joint
UR5e). Checked, each with its location:

- the cell's ``configurations`` (count and joint limits), in the cell file;
- the task's ``configurations`` and every joint vector a step refers to (Move
  ``joints``), in the task file (and in the files it includes);
- every configuration a step names (Move ``configuration``) is one of the
  task's own or one of the cell's (``home`` always exists: it defaults to the
  robot model's).

Without a cell nothing here runs: a Move to a configuration the task does not
define refers to the cell's, which only the cell can answer.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np

from pbd.cell.cell_file import cell_robot, fits
from pbd.cell.robots import RobotModel
from pbd.dsl.cell import CellFile
from pbd.dsl.diagnostics import has_errors, pointer_join
from pbd.dsl.loader import LoadedFile
from pbd.dsl.step_registry import Reference, StepRegistry, references, visits
from pbd.dsl.validate import ExtraCheck, InvalidFiles, validate_paths
from pbd.dsl.workspace import ResolvedTask, Workspace


def joint_problem(robot: RobotModel, joints: Iterable[float]) -> tuple[str, str] | None:
    """``(code, message)`` when ``joints`` does not fit the robot, else None."""
    q = np.asarray(list(joints), dtype=float)
    if fits(robot, q):
        return None
    if q.shape != (robot.nq,):
        found = f"expected {robot.nq} joint positions for {robot.name}, found {q.size}"
        return "joint-count", found
    outside = [
        f"joint {i + 1} ({robot.joint_names[i]}) is {q[i]:.4f} rad, outside "
        f"[{robot.q_min[i]:.4f}, {robot.q_max[i]:.4f}]"
        for i in range(robot.nq)
        if not robot.q_min[i] <= q[i] <= robot.q_max[i]
    ]
    return "joint-limits", f"outside the joint limits of {robot.name}: " + "; ".join(outside)


def _report(lf: LoadedFile, pointer: str, what: str, joints: Iterable[float], robot) -> None:
    problem = joint_problem(robot, joints)
    if problem is not None:
        lf.diag("error", problem[0], f"{what}: {problem[1]}", pointer)


def _joint_references(rt: ResolvedTask) -> Iterator[tuple[Reference, str, str]]:
    """Every configuration and joint vector the steps of a task (not of its includes)
    refer to, with its pointer."""
    for v in visits(rt, into_includes=False):
        for ref in references(v.kind, v.step, "configuration", "joints"):
            yield ref, v.at(*ref.at), v.step.type


def _includes(rt: ResolvedTask) -> Iterator[ResolvedTask]:
    yield rt
    for sub in rt.includes.values():
        yield from _includes(sub)


class _Checker:
    def __init__(self, cell_lf: LoadedFile, robot: RobotModel) -> None:
        self.cell: CellFile = cell_lf.model  # type: ignore[assignment]
        self.cell_lf = cell_lf
        self.robot = robot
        self.cell_names = {"home", *self.cell.configurations}
        self.seen: set[str] = set()

    def check_cell(self) -> None:
        for name, conf in self.cell.configurations.items():
            pointer = pointer_join("/configurations", name, "joints")
            _report(self.cell_lf, pointer, f"cell configuration {name!r}", conf.joints, self.robot)

    def check_task(self, root: ResolvedTask) -> None:
        for rt in _includes(root):
            if rt.file.display in self.seen:
                continue
            self.seen.add(rt.file.display)
            for name, conf in rt.task.configurations.items():
                pointer = pointer_join("/configurations", name, "joints")
                _report(rt.file, pointer, f"configuration {name!r}", conf.joints, self.robot)
            for ref, pointer, step_type in _joint_references(rt):
                self.check_reference(rt, ref, pointer, step_type)

    def check_reference(self, rt: ResolvedTask, ref: Reference, pointer: str, step_type: str):
        if ref.kind == "joints":
            _report(rt.file, pointer, f"{step_type} joints", ref.value, self.robot)
            return
        name = ref.value
        if name in rt.task.configurations or name in self.cell_names:
            return
        task_names = ", ".join(sorted(rt.task.configurations)) or "none"
        rt.file.diag(
            "error",
            "unknown-configuration",
            f"configuration {name!r} is defined neither by the task (its: {task_names}) nor by "
            f"the cell {self.cell.name!r} (its: {', '.join(sorted(self.cell_names))})",
            pointer,
        )


def _checker(ws: Workspace, cell_path: Path) -> _Checker | None:
    cell_lf = ws.load(cell_path)
    if not isinstance(cell_lf.model, CellFile) or has_errors(cell_lf.diagnostics):
        return None
    try:
        robot = cell_robot(cell_lf.model, cell_lf.path.parent)
    except (ValueError, OSError):
        return None  # the robot itself is the cell's problem, reported by its checks
    return _Checker(cell_lf, robot)


def configuration_check(
    task_paths: Iterable[Path], cell_path: Path, *, include_cell: bool = True
) -> ExtraCheck:
    """An extra check for :func:`pbd.dsl.validate.validate_paths`: the cell's own
    configurations (unless ``include_cell`` is False: :func:`pbd.bt.cell_checks.cell_checks`
    covers them), then the tasks'."""
    tasks = list(task_paths)

    def check(ws: Workspace) -> None:
        checker = _checker(ws, cell_path)
        if checker is None:
            return
        if include_cell:
            checker.check_cell()
        for path in tasks:
            lf = ws.load(path)
            if has_errors(lf.diagnostics):
                continue
            rt = ws.resolve_task(lf)
            if rt is not None:
                checker.check_task(rt)

    return check


def require_fitting_joints(
    task_path: Path, cell_path: Path, *, steps: StepRegistry | None = None
) -> None:
    """Raise :class:`InvalidFiles` when the task's joint vectors do not fit the cell's robot."""
    reports = validate_paths(
        [task_path, cell_path],
        workspace=Workspace(steps=steps),
        extra_checks=[configuration_check([task_path], cell_path)],
    )
    if not all(r.valid for r in reports):
        raise InvalidFiles(reports)
