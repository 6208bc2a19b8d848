"""One primitive built by hand on a minimal cell and ticked alone: no task file, no
compiler, no engine. Its phases are observed as they happen.

This is how a new primitive is unit-tested: a :class:`~pbd.bt.context.RunContext`
on the in-test backend (:mod:`tests.cell.minimal_backend`), a scene memory that
believes what a Perceive would have found, and ticks with the cell's clock between.
"""

from __future__ import annotations

import numpy as np
import pytest
from py_trees.common import Status

from pbd.bt.context import Event, RunContext
from pbd.bt.engine import load_cell
from pbd.bt.primitives.base import Phase, Primitive
from pbd.bt.primitives.grasp import GraspBehaviour
from pbd.cell.cell_file import tag_table
from pbd.cell.perception import CellPerception
from pbd.dsl.steps import Grasp
from pbd.perception.scene_memory import ObjectObservation, SceneMemory

from .minimal_backend import MinimalCell
from .rigs import SIM_CELL
from .test_minimal_engine import build_minimal_cell

TICK_S = 0.01


def _context(cell: MinimalCell, objects: dict) -> tuple[RunContext, list[Event]]:
    events: list[Event] = []
    eyes = CellPerception(cell.camera, tag_table(objects))
    return RunContext(cell, eyes, objects, SceneMemory(), events.append), events


def _tick(primitive: Primitive, cell: MinimalCell, max_s: float) -> list[str]:
    """Tick until the primitive ends; the phases it started, in order.

    Each phase's ``start`` is wrapped to note its name (several phases may pass
    in one tick: a poll that is already true moves on at once).
    """
    started: list[str] = []
    plan = primitive.plan

    def noted(phase: Phase) -> Phase:
        def start() -> None:
            started.append(phase.name)
            phase.start()

        return Phase(phase.name, start, phase.poll)

    primitive.plan = lambda: [noted(p) for p in plan()]
    end = cell.clock.now() + max_s
    while cell.clock.now() < end:
        primitive.tick_once()
        if primitive.status is not Status.RUNNING:
            break
        cell.clock.wait(TICK_S)
    return started


@pytest.fixture
def grasp_rig():
    cell_file, objects, _ = load_cell(SIM_CELL)
    cell = build_minimal_cell(cell_file, objects, SIM_CELL.parent)
    instance = cell_file.scene.instances[0]
    instance_id = f"{instance.type}#{instance.tag_id}"
    ctx, events = _context(cell, objects)
    # what a Perceive would have left in the memory: the box where it lies
    seen = ObjectObservation(instance_id, instance.type, cell.gripper.box.pose.copy(), 0.0)
    ctx.memory.update([seen], cell.clock.now())
    return cell, ctx, events, instance_id


def test_grasp_alone_goes_through_its_phases_and_holds(grasp_rig) -> None:
    cell, ctx, events, instance_id = grasp_rig
    step = Grasp(type="Grasp", object=instance_id)
    grasp = GraspBehaviour(ctx, step, "/steps/0", 1, f"Grasp {instance_id}")

    phases = _tick(grasp, cell, max_s=30.0)

    assert grasp.status is Status.SUCCESS, grasp.feedback_message
    assert phases == [
        "opening and moving to pre-grasp",
        "looking from pre-grasp",
        "approaching",
        "closing",
        "verifying closure",
        "retreating to post-grasp",
    ]
    estimate = ctx.memory.get(instance_id)
    assert estimate is not None and estimate.held
    assert cell.gripper.status().object_detected
    assert cell.gripper.box.pose[2, 3] > 0.05  # lifted with the gripper to post-grasp
    assert [(e.kind, e.label) for e in events] == [
        ("step_started", f"Grasp {instance_id}"),
        ("step_succeeded", f"Grasp {instance_id}"),
    ]


def test_grasp_alone_fails_clearly_when_the_object_is_not_where_believed(grasp_rig) -> None:
    cell, ctx, _, instance_id = grasp_rig
    cell.gripper.box.pose[:3, 3] += np.array([0.0, -0.3, 0.0])  # moved away meanwhile
    grasp = GraspBehaviour(ctx, Grasp(type="Grasp", object=instance_id), "/steps/0", 1, "Grasp")

    phases = _tick(grasp, cell, max_s=30.0)

    assert grasp.status is Status.FAILURE
    assert phases == ["opening and moving to pre-grasp", "looking from pre-grasp"]
    assert f"{instance_id} is not where it was last seen" in grasp.feedback_message
    assert not cell.gripper.status().object_detected
