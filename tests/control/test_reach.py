"""solve_ik: reachability by iterating the QP IK, within joint limits."""

from __future__ import annotations

import numpy as np
import pytest

from pbd.control.reach import solve_ik
from pbd.control.robot import RobotModel


@pytest.mark.parametrize("name", ["panda", "ur5e"])
def test_finds_reachable_poses_within_limits(name: str) -> None:
    model = RobotModel.builtin(name)
    rng = np.random.default_rng(21)
    for _ in range(8):
        q_goal = rng.uniform(model.q_min + 0.1, model.q_max - 0.1)
        target = model.fk(q_goal)
        result = solve_ik(model, target)
        assert result.success, result
        assert result.position_error <= 1e-4 and result.rotation_error <= 1e-3
        assert model.within_limits(result.q)
        reached = model.fk(result.q)
        assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) <= 1e-4
        assert result.iterations > 0


def test_unreachable_pose_reports_failure_and_best_effort(panda: RobotModel) -> None:
    target = panda.fk(panda.home)
    target[:3, 3] = [2.0, 0.0, 0.5]
    result = solve_ik(panda, target, restarts=2, max_iterations=200)
    assert not result.success
    assert 1.0 < result.position_error < 1.5  # the best it could do: stretched towards it
    assert panda.within_limits(result.q)


def test_starts_at_q0_and_is_deterministic(panda: RobotModel) -> None:
    target = panda.fk(panda.home + 0.2)
    a = solve_ik(panda, target, q0=panda.home)
    b = solve_ik(panda, target, q0=panda.home)
    assert a.success and np.array_equal(a.q, b.q)
    same = solve_ik(panda, panda.fk(panda.home), q0=panda.home)
    assert same.iterations == 0 and np.array_equal(same.q, panda.home)
    with pytest.raises(ValueError):
        solve_ik(panda, np.eye(3))
