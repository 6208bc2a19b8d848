"""The conformance rigs: one cell per backend, built once per module (the sim backend
starts device simulators on ptys) and reset by commands between tests.

On the franka rig (franky-sim, MuJoCo at 0.6-0.9x real time on a shared machine) the
whole suite takes ~2.5 min; CI runs the representative subset :data:`FRANKA_CI` (~1
min) and ``PBD_FRANKA_CONFORMANCE=all`` runs all of it."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest

from .rigs import RIGS, Rig

FRANKA_CI = {
    "test_the_cell_implements_the_interface",
    "test_joint_goal_arrives",
    "test_a_planned_trajectory_arrives_and_its_recorded_joints_are_clear",
    "test_a_trajectory_taking_over_passes_the_corner_without_stopping",
    "test_hold_while_moving_decelerates_within_the_joint_limits_and_comes_to_rest",
    "test_pose_goal_outside_the_workspace_is_rejected_and_the_arm_stays",
    "test_tcp_speed_never_exceeds_the_safety_limit[franka-joint]",
    "test_gripper_closes_on_the_object",
    "test_camera_frame_has_the_model_size_the_clock_stamp_and_the_camera_pose",
    "test_clock_wait_advances_now_by_dt_and_time_never_goes_backwards",
}
"""Conformance tests run on franka in CI: each part of the interface once (the pose goals,
the Hand's move and empty close also run in tests/cell/franka)."""


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if os.environ.get("PBD_FRANKA_CONFORMANCE") == "all":
        return
    skip = pytest.mark.skip(
        reason="on franka CI runs a representative subset of the conformance suite "
        "(franky-sim is slow); PBD_FRANKA_CONFORMANCE=all runs every test"
    )
    for item in items:
        callspec = getattr(item, "callspec", None)
        if callspec is None or not item.nodeid.startswith("tests/cell/test_conformance.py"):
            continue
        params = callspec.params
        if "franka" not in (params.get("backend_rig"), params.get("backend")):
            continue
        name = getattr(item, "originalname", item.name)
        if name not in FRANKA_CI and item.name not in FRANKA_CI:
            item.add_marker(skip)


@pytest.fixture(scope="module", params=sorted(RIGS))
def backend_rig(request: pytest.FixtureRequest) -> Iterator[Rig]:
    rig = RIGS[request.param]()
    try:
        yield rig
    finally:
        rig.cell.close()
        rig.stop()
