"""The engine perceives through pixels: object permanence and the look from the pre-grasp.

The sim world is changed behind the scene memory's back after the survey, as a
person moving a tray would: the grasp must notice it from the pre-grasp view.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pbd import geometry
from pbd.bt.engine import Engine

from .helpers import PANDA_CELL, STACKING, TENDING


def _run_until(engine: Engine, pointer: str, kind: str = "step_started") -> None:
    """Tick until the step at ``pointer`` emits ``kind``."""
    hit: list[bool] = []
    engine.subscribe(
        lambda e: hit.append(True) if e.kind == kind and e.pointer == pointer else None
    )
    while not hit and not engine.finished:
        engine.tick()
    assert hit, f"{pointer} never emitted {kind}"


def test_survey_estimates_come_from_pixels_with_submillimetre_error(examples: Path) -> None:
    with Engine.load(examples / STACKING, examples / PANDA_CELL) as engine:
        _run_until(engine, "/steps/2", "step_succeeded")
        image = engine.cell.camera.last_image
        assert image is not None and image.shape == (480, 640) and image.std() > 10
        for instance, obj in engine.cell.world.objects.items():
            est = engine.memory.get(instance)
            assert est is not None, f"{instance} not perceived"
            err = np.linalg.norm(est.pose[:3, 3] - obj.pose[:3, 3])
            assert err < 0.001, f"{instance}: {err * 1000:.2f} mm"


def test_grasp_finds_a_tray_moved_after_the_survey(examples: Path) -> None:
    """Moved 3 cm while out of mind: the pre-grasp look refreshes the pose, the stack succeeds."""
    with Engine.load(examples / TENDING, examples / PANDA_CELL) as engine:
        _run_until(engine, "/steps/3/alternatives/0")
        tray = engine.cell.world.objects["wafer_tray#1"]
        tray.pose = geometry.transform(tray.pose[:3, :3], tray.pose[:3, 3] + [0.03, 0.0, 0.0])
        report = engine.run()
    assert report.success, report.failure
    assert all(p["error_m"] <= 0.001 for p in report.placements)


def test_grasp_fails_clearly_when_the_object_is_gone(examples: Path) -> None:
    with Engine.load(examples / STACKING, examples / PANDA_CELL) as engine:
        _run_until(engine, "/steps/3/steps/0/steps/0")
        first = engine.ctx.bindings["tray"]
        gone = engine.cell.world.objects[first]
        gone.pose = geometry.transform(gone.pose[:3, :3], (0.45, 0.0, -0.75))  # on the floor
        report = engine.run()
    assert not report.success
    assert f"{first} is not where it was last seen" in report.failure
    assert "(/steps/3/steps/0/steps/0): " in report.failure
