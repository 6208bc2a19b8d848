"""The running step's target frames (what ``pbd run --ros2`` shows as ``taught/...`` on
/tf): Move's pose target, Grasp's and Place's TCP targets from the taught frames."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pbd import geometry
from pbd.bt.engine import Engine

from .helpers import PANDA_CELL, STACKING


def _until(engine: Engine, name: str) -> dict:
    while name not in engine.target_frames():
        assert not engine.finished, engine.report().failure
        engine.tick()
    return engine.target_frames()


def test_move_grasp_and_place_show_their_targets(examples: Path) -> None:
    with Engine.load(examples / STACKING, examples / PANDA_CELL, auto_confirm=True) as engine:
        assert engine.target_frames() == {}  # nothing runs yet
        survey = engine.task.task.poses["survey"]
        move = _until(engine, "move")
        assert np.allclose(move["move"], survey.matrix(), atol=1e-12)  # a world-frame pose
        grasp = _until(engine, "grasp")
        assert set(grasp) == {"object", "pre_grasp", "grasp", "post_grasp"}
        tray = next(e for e in engine.memory.instances() if np.array_equal(e.pose, grasp["object"]))
        taught = engine.ctx.objects[tray.object_type].grasp
        for name in ("pre_grasp", "grasp", "post_grasp"):
            expected = tray.pose @ getattr(taught, name).matrix()
            assert np.allclose(grasp[name], expected, atol=1e-12), name
        place = _until(engine, "place")
        assert set(place) == {"target", "pre_place", "place", "post_place"}
        plate = next(
            e for e in engine.memory.instances() if np.array_equal(e.pose, place["target"])
        )
        placing = engine.ctx.objects[tray.object_type].place_on[plate.object_type]
        held = engine.memory.get(tray.instance_id)
        tcp_T_object = geometry.invert(engine.cell.arm.tcp_pose()) @ held.pose
        # the TCP target puts the held tray at the taught place on the plate
        assert np.allclose(
            place["place"] @ tcp_T_object,
            plate.pose @ placing.place.matrix(),
            atol=1e-9,
        )
        engine.stop()
        engine.tick()
        assert engine.target_frames() == {}  # no step runs: no targets
