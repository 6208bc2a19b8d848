"""Pose controller convergence, singular paths and unreachable targets; joint mover."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pbd.control.controller import JointController, PoseController
from pbd.control.ik import PseudoinverseIK
from pbd.control.robot import RobotModel
from pbd.geometry import axis_angle, transform

DT = 1e-3


def _run(ctrl: PoseController, q: np.ndarray, target: np.ndarray, steps: int) -> np.ndarray:
    ctrl.reset(q)
    for _ in range(steps):
        qdot = ctrl.step(q, target, DT)
        assert np.all(np.abs(qdot) <= ctrl.model.v_max)
        q = q + qdot * DT
        assert ctrl.model.within_limits(q)
    return q


@pytest.mark.parametrize(("name", "count"), [("panda", 4), ("ur5e", 2)])
def test_converges_to_reachable_targets(name: str, count: int) -> None:
    model = RobotModel.builtin(name)
    rng = np.random.default_rng(5)
    for _ in range(count):
        goal_q = np.clip(model.home + rng.uniform(-0.6, 0.6, model.nq), model.q_min, model.q_max)
        target = model.fk(goal_q)
        ctrl = PoseController(model)
        q = _run(ctrl, model.home.copy(), target, 5000)
        pos, rot = ctrl.pose_error(q, target)
        assert pos < 1e-4  # 0.1 mm
        assert math.degrees(rot) < 0.05
        assert ctrl.pid.mode == "fast"


def test_large_rotation_target_converges(panda: RobotModel) -> None:
    start = panda.fk(panda.home)
    target = transform(axis_angle([0, 0, 1], 2.5) @ start[:3, :3], start[:3, 3] + [0.0, 0.1, 0.0])
    ctrl = PoseController(panda)
    q = _run(ctrl, panda.home.copy(), target, 6000)
    pos, rot = ctrl.pose_error(q, target)
    assert pos < 1e-4 and math.degrees(rot) < 0.05


def test_path_through_the_elbow_singularity_stays_bounded(panda: RobotModel) -> None:
    """Follow an elbow sweep through the stretched (singular) pose, posture = the sweep."""
    q_start = panda.home.copy()
    q_start[1], q_start[3] = 0.6, -1.2
    q_end = q_start.copy()
    q_end[3] = -0.1  # the elbow passes -0.477 rad: arm fully stretched
    ctrl = PoseController(panda)
    q = q_start.copy()
    ctrl.reset(q)
    errors, elbow, sigma = [], [], []
    steps = 3000
    for i in range(steps + 2500):
        ref = q_start + min(i / steps, 1.0) * (q_end - q_start)
        target = panda.fk(ref)
        qdot = ctrl.step(q, target, DT, ref)
        assert np.all(np.abs(qdot) <= panda.v_max)
        q = q + qdot * DT
        errors.append(ctrl.pose_error(q, target)[0])
        elbow.append(q[3])
        sigma.append(ctrl.last.sigma_min)
    elbow_arr, err = np.array(elbow), np.array(errors)
    assert elbow_arr.min() < -0.5 and elbow_arr.max() > -0.45  # went through the stretch
    assert min(sigma) < 0.01
    # The error is the PID's tracking lag (the target moves); the singularity adds none.
    lag = err[500:1000].max()
    assert err[:steps].max() < 1.2 * lag and lag < 0.03
    assert err[-1] < 1e-4  # and it settles on the end pose


def test_unreachable_target_moves_towards_it_and_stays_bounded(panda: RobotModel) -> None:
    start = panda.fk(panda.home)
    target = start.copy()
    target[:3, 3] = [1.6, 0.3, 0.5]  # beyond the 0.855 m reach
    ctrl = PoseController(panda)
    paper = PoseController(panda, ik=PseudoinverseIK(panda))
    q, qp = panda.home.copy(), panda.home.copy()
    ctrl.reset(q)
    paper.reset(qp)
    distance = [np.linalg.norm(target[:3, 3] - start[:3, 3])]
    paper_peak = 0.0
    for _ in range(4000):
        qdot = ctrl.step(q, target, DT)
        assert np.all(np.isfinite(qdot)) and np.all(np.abs(qdot) <= panda.v_max)
        q = q + qdot * DT
        assert panda.within_limits(q)
        distance.append(np.linalg.norm(target[:3, 3] - panda.fk(q)[:3, 3]))
        if np.all(np.isfinite(qp)) and np.abs(qp).max() < 1e3:
            qdp = paper.step(qp, target, DT)
            paper_peak = max(paper_peak, float(np.abs(qdp).max()))
            qp = qp + qdp * DT
    d = np.array(distance)
    assert d[-1] < d[0] - 0.3  # got much closer
    assert np.all(np.diff(d) < 1e-4)  # never moved away from it (direction kept)
    assert ctrl.last.damped
    assert paper_peak > 100 * panda.v_max.max()  # the paper's law blows up


def test_joint_controller_respects_speed_acceleration_and_lands(panda: RobotModel) -> None:
    ctrl = JointController(panda)
    q = panda.home.copy()
    goal = np.clip(
        panda.home + np.array([1.5, -0.5, 1.0, 0.8, -1.2, 1.0, -2.0]), panda.q_min, panda.q_max
    )
    prev = np.zeros(panda.nq)
    for _ in range(5000):
        qdot = ctrl.step(q, goal, DT)
        assert np.all(np.abs(qdot) <= panda.v_max + 1e-12)
        assert np.all(np.abs(qdot - prev) <= panda.a_max * DT + 1e-12)
        prev = qdot
        q = q + qdot * DT
        assert panda.within_limits(q)
        if ctrl.done(q, goal):
            break
    assert ctrl.done(q, goal)
    assert np.allclose(q, goal, atol=1e-4)
    # Beyond a limit the target is clipped into the range.
    far = panda.q_max + 1.0
    ctrl.reset()
    for _ in range(6000):
        q = q + ctrl.step(q, far, DT) * DT
        assert panda.within_limits(q)
    assert np.allclose(q, panda.q_max, atol=1e-3)
