"""QP differential IK: strict nullspace, limits, singularities, solver agreement."""

from __future__ import annotations

import numpy as np
import pytest

from pbd.control.ik import DifferentialIK, PseudoinverseIK, braking_bounds
from pbd.control.robot import RobotModel

DT = 1e-3


def _random_case(model: RobotModel, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """A configuration well inside the limits and away from singularities, a twist, a posture."""
    while True:
        q = rng.uniform(model.q_min + 0.4, model.q_max - 0.4)
        if np.linalg.svd(model.jacobian(q), compute_uv=False)[-1] > 0.08:
            break
    twist = rng.normal(size=6) * np.r_[0.05, 0.05, 0.05, 0.2, 0.2, 0.2]
    posture = rng.uniform(model.q_min, model.q_max)
    return q, twist, posture


@pytest.mark.parametrize("always_solve", [False, True])
def test_posture_never_leaks_into_the_task_without_binding_limits(
    panda: RobotModel, always_solve: bool
) -> None:
    ik = DifferentialIK(panda, posture_gain=0.5, always_solve=always_solve)
    rng = np.random.default_rng(7)
    worst = 0.0
    moved = 0
    for _ in range(200):
        q, twist, posture = _random_case(panda, rng)
        sol = ik.solve(q, twist, posture, DT)
        if sol.scale < 1.0:  # a bound binds: covered by the priority test
            continue
        J = panda.jacobian(q)
        worst = max(worst, np.linalg.norm(J @ sol.qdot - twist) / np.linalg.norm(twist))
        plain = ik.solve(q, twist, None, DT)
        moved += np.linalg.norm(sol.qdot - plain.qdot) > 1e-3  # the posture did act
        assert sol.solved == always_solve
    assert worst <= 1e-6
    assert worst <= 1e-12  # in fact only rounding
    assert moved > 150


def test_matches_the_paper_law_when_nothing_binds(panda: RobotModel) -> None:
    ik = DifferentialIK(panda, posture_gain=0.5)
    paper = PseudoinverseIK(panda, posture_gain=0.5)
    rng = np.random.default_rng(8)
    for _ in range(50):
        q, twist, posture = _random_case(panda, rng)
        sol = ik.solve(q, twist * 0.2, posture * 0.0 + q + 0.05, DT)
        assert sol.scale == 1.0
        ref = paper.solve(q, twist * 0.2, q + 0.05, DT)
        assert np.allclose(sol.qdot, ref.qdot, atol=1e-10)


def test_solver_shortcut_and_backends_agree(panda: RobotModel) -> None:
    rng = np.random.default_rng(9)
    fast = DifferentialIK(panda)
    daqp_always = DifferentialIK(panda, always_solve=True)
    osqp = DifferentialIK(panda, solver="osqp")
    via_qpsolvers = DifferentialIK(panda, solver="qpsolvers:daqp", always_solve=True)
    for _ in range(30):
        q, twist, posture = _random_case(panda, rng)
        twist *= rng.choice([1.0, 30.0])  # half of them bind the velocity limits
        a = fast.solve(q, twist, posture, DT)
        b = daqp_always.solve(q, twist, posture, DT)
        c = osqp.solve(q, twist, posture, DT)
        d = via_qpsolvers.solve(q, twist, posture, DT)
        assert np.allclose(a.qdot, d.qdot, atol=1e-9)
        assert np.allclose(a.qdot, b.qdot, atol=1e-9) and a.scale == pytest.approx(b.scale)
        assert np.allclose(a.qdot, c.qdot, atol=1e-5) and a.scale == pytest.approx(c.scale, 1e-6)
    with pytest.raises(ValueError, match="not available"):
        DifferentialIK(panda, solver="no-such-solver")


def test_binding_limits_scale_the_twist_keep_its_direction_and_priority(
    panda: RobotModel,
) -> None:
    q = panda.home.copy()
    q[3] = panda.q_max[3] - 0.002  # elbow 2 mrad from its limit
    J = panda.jacobian(q)
    twist = J @ np.r_[0.0, 0.3, 0.0, 0.8, 0.0, -0.3, 0.0]  # needs the elbow to go up
    strong_posture = panda.q_min.copy()  # pulls every joint hard
    with_posture = DifferentialIK(panda, posture_gain=5.0).solve(q, twist, strong_posture, DT)
    alone = DifferentialIK(panda).solve(q, twist, None, DT)
    lo, hi = braking_bounds(q, panda.q_min, panda.q_max, panda.v_max, panda.a_max, DT)
    for sol in (with_posture, alone):
        assert 0.0 < sol.scale < 1.0 and sol.solved
        assert np.all(sol.qdot <= hi + 1e-12) and np.all(sol.qdot >= lo - 1e-12)
        achieved = J @ sol.qdot
        assert np.allclose(achieved, sol.scale * twist, atol=1e-9 * np.linalg.norm(twist))
    # The posture yields to the task: it costs the task at most 1e-6 of its scale.
    assert abs(with_posture.scale - alone.scale) <= 1e-6 * alone.scale


def test_braking_bounds_contain_zero_and_stop_at_the_limit(panda: RobotModel) -> None:
    rng = np.random.default_rng(3)
    for _ in range(200):
        q = rng.uniform(panda.q_min - 0.2, panda.q_max + 0.2)
        lo, hi = braking_bounds(q, panda.q_min, panda.q_max, panda.v_max, panda.a_max, DT)
        assert np.all(lo <= 0.0) and np.all(hi >= 0.0)
        assert np.all(hi <= panda.v_max) and np.all(lo >= -panda.v_max)
        assert np.all(q + hi * DT <= np.maximum(panda.q_max, q) + 1e-12)
    # Riding the bound into a limit decelerates by at most a_max (discrete time, exact).
    q, v = np.array(panda.home), np.zeros(7)
    for _ in range(3000):
        _, hi = braking_bounds(q, panda.q_min, panda.q_max, panda.v_max, panda.a_max, DT)
        v_new = hi.copy()
        assert np.all(v_new - v >= -panda.a_max * DT * (1 + 1e-6))
        v = v_new
        q = q + v * DT
    assert np.all(q <= panda.q_max) and np.allclose(q, panda.q_max, atol=1e-4)


def test_hot_path_bounds_equal_the_reference_function(panda: RobotModel) -> None:
    ik = DifferentialIK(panda, position_margin=0.0)
    rng = np.random.default_rng(4)
    for dt in (1e-3, 4e-3):
        for _ in range(300):
            q = rng.uniform(panda.q_min - 0.1, panda.q_max + 0.1)
            if rng.random() < 0.5:  # half the time one joint sits right at a limit
                j = rng.integers(0, 7)
                q[j] = panda.q_max[j] - rng.uniform(0, 0.01)
            lo, hi = ik.bounds(q, dt)
            ik._bounds.compute(q, dt, ik._lo, ik._hi)
            assert np.allclose(lo, ik._lo, atol=1e-12) and np.allclose(hi, ik._hi, atol=1e-12)
            if ik._bounds.far(q, dt):  # the shortcut's claim: bounds are exactly +-v_max
                assert np.array_equal(hi, panda.v_max) and np.array_equal(lo, -panda.v_max)
        assert ik._bounds.far(panda.home, DT)


@pytest.mark.parametrize("name", ["panda", "ur5e"])
def test_zero_limit_violations_over_long_randomised_runs(name: str) -> None:
    model = RobotModel.builtin(name)
    ik = DifferentialIK(model, posture_gain=2.0)
    rng = np.random.default_rng(11)
    q = model.home.copy()
    steps = 0
    for _ in range(20):  # 20 random segments, 400 steps each
        twist = rng.normal(size=6) * np.r_[0.3, 0.3, 0.3, 1.5, 1.5, 1.5]
        posture = rng.uniform(model.q_min - 0.5, model.q_max + 0.5)  # even outside the range
        for _ in range(400):
            sol = ik.solve(q, twist, posture, DT)
            assert np.all(np.abs(sol.qdot) <= model.v_max)
            q = q + sol.qdot * DT
            assert np.all(q >= model.q_min) and np.all(q <= model.q_max)
            steps += 1
    assert steps == 8000


@pytest.mark.parametrize("with_posture", [False, True])
def test_stays_bounded_where_the_pseudoinverse_blows_up(
    panda: RobotModel, with_posture: bool
) -> None:
    """Drive the TCP straight out of reach: the arm stretches into the elbow singularity."""
    q0 = panda.home.copy()
    outward = panda.fk(q0)[:3, 3] - panda.frame_pose(q0, "panda_link2")[:3, 3]
    outward[2] = 0.0
    twist = np.r_[0.2 * outward / np.linalg.norm(outward), 0.0, 0.0, 0.0]
    ik = DifferentialIK(panda)
    paper = PseudoinverseIK(panda)
    q, qp = q0.copy(), q0.copy()
    commands = []
    paper_peak = 0.0
    sigma_low = 1.0
    for _ in range(5000):
        sol = ik.solve(q, twist, q0 if with_posture else None, DT)
        assert np.all(np.abs(sol.qdot) <= panda.v_max)
        achieved = panda.jacobian(q) @ sol.qdot
        if np.linalg.norm(achieved) > 1e-6:  # never pushed backwards
            assert achieved @ twist > 0.0
        commands.append(sol.qdot)
        q = q + sol.qdot * DT
        sigma_low = min(sigma_low, sol.sigma_min)
        if np.isfinite(qp).all():
            ref = paper.solve(qp, twist, q0, DT)
            paper_peak = max(paper_peak, float(np.abs(ref.qdot).max()))
            qp = qp + ref.qdot * DT
    # It really went into the singular region (the posture, acting along the
    # damped direction too, holds the elbow just short of straight).
    assert sigma_low < (0.02 if with_posture else 1e-3)
    assert paper_peak > 10 * panda.v_max.max()  # the paper's law does blow up
    change = np.diff(np.array(commands), axis=0)
    assert np.abs(change).max() < 0.1  # bounded change (rad/s per 1 ms step)
    # No chatter: the command does not flip back and forth between steps.
    flips = (change[1:] * change[:-1] < 0) & (np.abs(change[1:]) > 1e-3)
    flips &= np.abs(change[:-1]) > 1e-3
    assert flips.sum() <= 5
