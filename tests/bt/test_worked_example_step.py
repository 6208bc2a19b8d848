"""The worked example of ``docs/architecture.md`` ("Adding a step type"): a new primitive
declared in one module (this one, not shipped) is validated, compiled, checked for
reachability and clearance on a cell, and run, without touching any other module.

``Hover`` holds the TCP ``height`` above an object's taught pre-grasp (where an
operator can look at it, or a camera on the flange can inspect it).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field

from pbd.bt.clearance_check import clearance_check
from pbd.bt.compiler import Compiler
from pbd.bt.primitives.base import Phase, Primitive, StepFailure
from pbd.bt.reachability import reachability_check
from pbd.bt.render import render_tree
from pbd.cell.interfaces import PoseGoal
from pbd.dsl.objects import ObjectType
from pbd.dsl.step_registry import ReachScene, ReachTarget, Reference, StepCheck, StepKind
from pbd.dsl.steps import ObjectRef, StepBase, builtin_steps
from pbd.dsl.validate import load_task, validate_paths
from pbd.dsl.workspace import Workspace
from pbd.geometry import Matrix

from .helpers import PANDA_CELL, run

# -- the step type: model, declaration and behaviour, all here -----------------------


class Hover(StepBase):
    """Hold the TCP above an object's taught pre-grasp."""

    type: Literal["Hover"]
    object: ObjectRef
    height: float = Field(0.05, ge=0, description="m above the pre-grasp, along world z")
    timeout: float = Field(10.0, gt=0, description="seconds before the step fails")


def hover_pose(world_T_object: Matrix, otype: ObjectType, height: float) -> Matrix:
    world_T_tcp = world_T_object @ otype.grasp.pre_grasp.matrix()
    world_T_tcp[2, 3] += height
    return world_T_tcp


def _check(c: StepCheck) -> None:
    otype = c.object("object")
    if otype is not None and otype.grasp is None:
        message = f"{otype.name!r} has no taught grasp to hover over"
        c.report("error", "no-grasp", message, ("object",))


def _reach(step: Hover, scene: ReachScene, scope: Mapping[str, str]):
    otype = scene.object_type(step.object, scope)
    for instance, world_T_object in scene.candidates(step.object, scope):
        pose = hover_pose(world_T_object, otype, step.height)
        yield ReachTarget(("object",), f"hover above {instance}", pose)


class HoverBehaviour(Primitive):
    kind = "Hover"
    step: Hover

    def plan(self) -> list[Phase]:
        estimate = self.ctx.estimate(self.step.object)
        if estimate is None:
            raise StepFailure(f"{self.step.object} is not in the scene memory (Perceive it first)")
        otype = self.ctx.objects[estimate.object_type]
        self.target = hover_pose(estimate.pose, otype, self.step.height)
        return [self.motion("hovering", lambda: PoseGoal(self.target, 0.001, 0.01))]


HOVER = StepKind(
    Hover,
    behaviour=HoverBehaviour,
    detail=lambda step: f"over {step.object}",
    references=lambda step: [Reference("object", ("object",), step.object)],
    check=_check,
    reach=_reach,
    example={"type": "Hover", "object": "wafer_tray#3", "height": 0.1},
)

# -- the tests ----------------------------------------------------------------------

STEPS = builtin_steps().with_kinds(HOVER)


def _task(examples: Path, hover: dict) -> Path:
    task = {
        "schema_version": 1,
        "kind": "task",
        "name": "hover_over_a_tray",
        "objects": [{"include": "objects/trays.json"}],
        "poses": {
            "survey": {
                "frame": "world",
                "position": {"x": 0.45, "y": 0.05, "z": 0.62},
                "orientation": {"x": 1.0, "y": 0.0, "z": 0.0, "w": 0.0},
            }
        },
        "steps": [
            {"type": "Move", "configuration": "home"},
            {"type": "Move", "to": "survey"},
            {"type": "Perceive", "objects": ["wafer_tray"]},
            {"type": "Hover", **hover},
            {"type": "Move", "to": "survey"},
        ],
    }
    path = examples / "hover.json"  # rewritten by each test: one task at a time
    path.write_text(json.dumps(task, indent=2), encoding="utf-8")
    return path


def _diagnostics(paths: list[Path], steps=STEPS, extra=()) -> list[tuple[str, str, str]]:
    reports = validate_paths(paths, workspace=Workspace(steps=steps), extra_checks=extra)
    return [(d.code, d.pointer, d.message) for r in reports for d in r.diagnostics]


def test_without_its_declaration_the_step_is_unknown(examples: Path) -> None:
    task = _task(examples, {"object": "wafer_tray"})
    (found,) = [d for d in _diagnostics([task], steps=builtin_steps()) if d[0] == "step-type"]
    assert found[1] == "/steps/3/type"
    assert "unknown step type 'Hover'" in found[2]


def test_validated_with_its_references_checked(examples: Path) -> None:
    assert _diagnostics([_task(examples, {"object": "wafer_tray"})]) == []
    wrong = _diagnostics([_task(examples, {"object": "wafer_trya"})])
    assert [(code, ptr) for code, ptr, _ in wrong] == [("unknown-object", "/steps/3/object")]
    bad_field = _diagnostics([_task(examples, {"object": "wafer_tray", "height": -1})])
    assert [(code, pointer) for code, pointer, _ in bad_field] == [("value", "/steps/3/height")]


def test_reachability_and_clearance_check_its_frames(examples: Path) -> None:
    cell = examples / PANDA_CELL

    def checked(hover: dict) -> list[tuple[str, str, str]]:
        task = _task(examples, hover)
        extra = [reachability_check(task, cell), clearance_check(task, cell)]
        return _diagnostics([task, cell], extra=extra)

    assert checked({"object": "wafer_tray", "height": 0.05}) == []
    far = checked({"object": "wafer_tray#1", "height": 1.5})
    assert [(code, pointer) for code, pointer, _ in far] == [("unreachable", "/steps/3/object")]
    assert "hover above wafer_tray#1 is not reachable" in far[0][2]


def test_compiled_as_a_leaf_of_the_tree(examples: Path) -> None:
    task, _ = load_task(_task(examples, {"object": "wafer_tray"}), steps=STEPS)
    tree = render_tree(Compiler(None).compile(task))
    assert "    <Hover> Hover over wafer_tray  @/steps/3" in tree.splitlines()


def test_runs_on_the_sim_cell(examples: Path) -> None:
    task = _task(examples, {"object": "wafer_tray#2", "height": 0.08})
    result = run(task, examples / PANDA_CELL, steps=STEPS)
    report = result.report
    assert report.success, report.failure
    assert [(r.primitive, r.status) for r in report.steps][3] == ("Hover", "success")
    (hover,) = [p for p in result.engine.compiler.primitives if isinstance(p, HoverBehaviour)]
    tray = result.engine.cell.truth.pose("wafer_tray#2")  # the sim's ground truth, for the test
    otype = result.engine.ctx.objects["wafer_tray"]
    expected = hover_pose(tray, otype, 0.08)
    # the perceived tray was where it is, so the TCP hovered where the task meant
    assert np.linalg.norm(hover.target[:3, 3] - expected[:3, 3]) < 0.002


def test_labelled_by_its_declaration() -> None:
    step = Hover.model_validate(HOVER.example)
    assert STEPS.label(step) == "Hover over wafer_tray#3"
    assert STEPS.label(step.model_copy(update={"name": "inspect"})) == "inspect"
