"""Backends by name: the cell file's ``backend`` picks the builder of its cell.

This module and each backend's ``build`` module are the only places that
know both the cell-file model (``pbd.dsl.cell``) and a backend's classes;
everything else opens a cell here and sees only :class:`~pbd.cell.interfaces.Cell`.
A backend's own settings are the cell file's block of the backend's name.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import get_args

import numpy as np

from pbd.cell.interfaces import Cell
from pbd.cell.perturbation import CellPerturbation
from pbd.cell.robots import RobotModel, load_robot
from pbd.dsl.cell import CellFile
from pbd.dsl.objects import ObjectType
from pbd.perception.perceive import TagMount, TagTable

Builder = Callable[[CellFile, dict[str, ObjectType], Path], Cell]
PerturbedBuilder = Callable[[CellFile, dict[str, ObjectType], Path, CellPerturbation], Cell]


def _sim(cell: CellFile, objects: dict[str, ObjectType], base_dir: Path) -> Cell:
    from pbd.cell.sim.build import build_sim_cell

    return build_sim_cell(cell, objects, base_dir)


def _sim_perturbed(
    cell: CellFile, objects: dict[str, ObjectType], base_dir: Path, perturbation: CellPerturbation
) -> Cell:
    from pbd.cell.sim.build import build_sim_cell

    return build_sim_cell(cell, objects, base_dir, perturbation)


def _franka(cell: CellFile, objects: dict[str, ObjectType], base_dir: Path) -> Cell:
    from pbd.cell.franka.build import build_franka_cell

    return build_franka_cell(cell, objects, base_dir)


def _ros2(cell: CellFile, objects: dict[str, ObjectType], base_dir: Path) -> Cell:
    from pbd.cell.ros2.build import build_ros2_cell

    return build_ros2_cell(cell, objects, base_dir)


BACKENDS: dict[str, Builder] = {"sim": _sim, "franka": _franka, "ros2": _ros2}
"""Backend name -> builder (imported on use: a backend's drivers load only when chosen)."""
PERTURBABLE: dict[str, PerturbedBuilder] = {"sim": _sim_perturbed}
"""Backends that can simulate a :class:`CellPerturbation` (a real cell's truth is its own)."""

assert set(BACKENDS) == set(get_args(CellFile.model_fields["backend"].annotation)), (
    "the cell file's backend names and the registry must agree"
)


def open_cell(
    cell: CellFile,
    objects: dict[str, ObjectType],
    base_dir: Path,
    perturbation: CellPerturbation | None = None,
) -> Cell:
    """The cell a cell file describes, built by its backend; a ``perturbation`` (a
    certification trial) needs a backend that simulates it."""
    if cell.backend not in BACKENDS:
        known = ", ".join(sorted(BACKENDS))
        raise ValueError(f"unknown backend {cell.backend!r}; known: {known}")
    if perturbation is None:
        return BACKENDS[cell.backend](cell, objects, base_dir)
    if cell.backend not in PERTURBABLE:
        able = ", ".join(sorted(PERTURBABLE))
        raise ValueError(
            f"the {cell.backend} backend cannot simulate perturbations (only {able} can): "
            "certify a task on a simulated cell"
        )
    return PERTURBABLE[cell.backend](cell, objects, base_dir, perturbation)


def cell_robot(cell: CellFile, base_dir: Path) -> RobotModel:
    """The cell's robot model: its TCP at ``robot.tcp``, its home the cell's ``home``.

    A ``home`` that does not fit the robot is left out here (the model keeps its
    own); :mod:`pbd.bt.joint_checks` reports it with its location.
    """
    spec = cell.robot
    robot = load_robot(
        spec.model,
        base_dir,
        tcp_frame=spec.tcp_frame,
        joints=spec.joints,
        tool_T_tcp=spec.tcp.matrix(),
    )
    home = cell.configurations.get("home")
    if home is not None and fits(robot, home.joints):
        robot.home = np.asarray(home.joints, dtype=float)
    return robot


def fits(robot: RobotModel, joints) -> bool:
    """Whether a joint vector has the robot's joint count and lies within its limits."""
    q = np.asarray(joints, dtype=float)
    return q.shape == (robot.nq,) and robot.within_limits(q)


def cell_configurations(cell: CellFile, robot: RobotModel) -> dict[str, np.ndarray]:
    """The cell's named joint configurations; ``home`` is always one of them."""
    named = {name: np.asarray(c.joints, dtype=float) for name, c in cell.configurations.items()}
    return {"home": robot.home.copy(), **named}


def tag_table(objects: Mapping[str, ObjectType]) -> TagTable:
    """Which tag names which instance of which type, and where it sits on it.

    Instance k of a type carries the k-th id of each tag face; the table is
    built from the types alone, so it serves any cell, real or simulated.
    """
    mounts = []
    for otype in objects.values():
        for k, instance_tag in enumerate(otype.instance_tag_ids):
            instance_id = f"{otype.name}#{instance_tag}"
            size = (otype.dimensions.x, otype.dimensions.y, otype.dimensions.z)
            mounts += [
                TagMount(
                    face.ids[k],
                    face.size,
                    instance_id,
                    otype.name,
                    face.pose.matrix(),
                    face.family,
                    object_size=size,
                )
                for face in otype.tags
                if k < len(face.ids)  # a face with fewer ids is not printed on every instance
            ]
    return TagTable(mounts)
