"""Every shipped example runs to success on its sim cell, placing to the millimetre.

Each example runs once (module-scoped fixture); the tests then read its
report, its JSON form and the event stream it produced.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import pytest

from pbd.bt.behaviours import resolve
from pbd.dsl.step_plugins import installed_steps

from .helpers import (
    PANDA_CELL,
    PLACEMENT_BAR_M,
    SORTING,
    SORTING_CELL,
    STACKING,
    TENDING,
    Run,
    run,
)

PRIMITIVE_TYPES = {k.name for k in installed_steps().kinds if isinstance(resolve(k), type)}
"""The step types whose behaviour is a primitive (a leaf of the tree)."""

CASES = {
    STACKING: (PANDA_CELL, 3),
    TENDING: (PANDA_CELL, 2),
    SORTING: (SORTING_CELL, 3),
}
"""example -> (its cell, how many placements it makes)."""


@pytest.fixture(scope="module")
def runs(examples: Path) -> Callable[[str], Run]:
    """Each example's run, made the first time a test asks for it."""
    cache: dict[str, Run] = {}

    def get(name: str) -> Run:
        if name not in cache:
            # sort_parts starts with a Confirm step: the operator says yes through the engine
            cache[name] = run(examples / name, examples / CASES[name][0], auto_confirm=True)
        return cache[name]

    return get


@pytest.fixture(params=sorted(CASES))
def done(request: pytest.FixtureRequest, runs: Callable[[str], Run]) -> tuple[str, Run]:
    return request.param, runs(request.param)


def test_example_succeeds(done: tuple[str, Run]) -> None:
    _, result = done
    report = result.report
    assert report.success, report.failure
    assert report.status == "success"
    assert report.failure == ""
    assert all(step.status == "success" for step in report.steps), report.steps


def test_every_placement_within_a_millimetre(done: tuple[str, Run]) -> None:
    name, result = done
    placements = result.report.placements
    assert len(placements) == CASES[name][1]
    for placement in placements:
        assert not placement["fell"], placement
        assert 0.0 <= placement["error_m"] <= PLACEMENT_BAR_M, placement
        assert placement["error_source"] == "perceived"
        assert 0.0 <= placement["true_error_m"] <= PLACEMENT_BAR_M, placement  # sim truth
    # every instance placed is a different one, except the tray tending moves twice
    objects = [p["object"] for p in placements]
    assert len(set(objects)) == (1 if name == TENDING else len(objects))


def test_report_json_has_the_documented_fields(done: tuple[str, Run]) -> None:
    _, result = done
    data = json.loads(json.dumps(result.report.as_json()))
    assert data["success"] is True
    assert data["sim_time_s"] > 0.0
    assert data["wall_time_s"] > 0.0
    assert data["steps"]
    for step in data["steps"]:
        assert {"pointer", "primitive", "status", "duration_s"} <= set(step)
        assert step["pointer"].startswith(("/steps/", "tasks/go_home.json#/steps/"))
        assert step["primitive"] in PRIMITIVE_TYPES
        assert step["duration_s"] >= 0.0
    for placement in data["placements"]:
        assert {"object", "error_m"} <= set(placement)
    durations = sum(s["duration_s"] for s in data["steps"])
    assert durations == pytest.approx(data["sim_time_s"], abs=0.5)
    # where the time went: every step's active time is charged to one of four kinds
    shares = data["time_shares_s"]
    assert set(shares) == {"motion", "gripper", "looking", "waiting"}
    assert sum(shares.values()) == pytest.approx(durations, abs=0.5)
    assert shares["motion"] > shares["gripper"] > 0.0
    cycles = data["cycle_times_s"]
    assert [c["object"] for c in cycles] == [p["object"] for p in data["placements"]]
    assert sum(c["seconds"] for c in cycles) <= data["sim_time_s"]
    assert all(c["seconds"] > 0.0 for c in cycles)


def test_events_frame_every_step(done: tuple[str, Run]) -> None:
    _, result = done
    lifecycle = [
        e for e in result.events if e.kind in ("run_started", "step_started", "step_succeeded",
                                                "step_failed", "run_finished")
    ]  # fmt: skip
    assert lifecycle[0].kind == "run_started"
    assert lifecycle[-1].kind == "run_finished"
    assert lifecycle[-1].message == "success"
    assert [e.kind for e in lifecycle[1:-1]] == ["step_started", "step_succeeded"] * (
        (len(lifecycle) - 2) // 2
    )
    # each start is closed by the success of the same step, at a later or equal time
    pairs = zip(lifecycle[1:-1:2], lifecycle[2:-1:2], strict=True)
    for started, succeeded in pairs:
        assert started.pointer == succeeded.pointer
        assert started.time <= succeeded.time
    times = [e.time for e in result.events]
    assert times == sorted(times)
    assert len(result.kinds("step_started")) == len(result.report.steps)


def test_placements_are_announced(done: tuple[str, Run]) -> None:
    _, result = done
    announced = [e.data["object"] for e in result.kinds("placement")]
    assert announced == [p["object"] for p in result.report.placements]


def test_stacking_stacks_every_tray_on_the_plate(runs: Callable[[str], Run]) -> None:
    """The paper's task: the three trays end up one on top of the other on the plate."""
    world = runs(STACKING).engine.cell.world
    trays = sorted(
        (o for o in world.objects.values() if o.object_type == "wafer_tray"),
        key=lambda o: o.pose[2, 3],
    )
    supports = [t.resting_on for t in trays]
    assert supports[0] == "stack_plate#20"
    assert supports[1:] == [t.instance_id for t in trays[:-1]]
    plate = world.objects["stack_plate#20"]
    assert trays[0].pose[2, 3] == pytest.approx(plate.top_z(), abs=1e-9)
