"""Task-space PID: SO(3) error, dual gains with hysteresis, anti-windup, no kicks."""

from __future__ import annotations

import numpy as np
import pytest

from pbd.control.pid import PIDGains, TaskSpacePID, pose_error
from pbd.geometry import axis_angle, transform


def _at(x: float) -> np.ndarray:
    return transform(None, (x, 0.0, 0.0))


def test_pose_error_uses_the_log_map_for_large_rotations() -> None:
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    current = transform(axis_angle([0, 0, 1], 0.3), (0.1, 0.2, 0.3))
    target = transform(axis_angle(axis, 3.0) @ current[:3, :3], (0.4, 0.2, 0.0))
    e = pose_error(current, target)
    assert np.allclose(e[:3], [0.3, 0.0, -0.3])
    assert np.allclose(e[3:], 3.0 * axis, atol=1e-12)


def test_saturation_keeps_the_screw_direction() -> None:
    gains = PIDGains(kp_linear=1.0, kp_angular=1.0)
    pid = TaskSpacePID(slow=gains, fast=gains, max_linear_speed=0.25, max_angular_speed=1.0)
    current = np.eye(4)
    target = transform(axis_angle([0, 0, 1], 2.0), (0.3, 0.4, 0.0))
    twist = pid.update(current, target, 0.001)
    unsaturated = pose_error(current, target)  # kp = 1: the twist before saturation
    assert pid.saturated
    assert np.linalg.norm(twist[:3]) <= 0.25 + 1e-12 and np.linalg.norm(twist[3:]) <= 1.0 + 1e-12
    assert np.allclose(twist / np.linalg.norm(twist), unsaturated / np.linalg.norm(unsaturated))
    near = transform(axis_angle([0, 0, 1], 0.1), (0.01, 0.0, 0.0))
    small = TaskSpacePID(slow=gains, fast=gains).update(current, near, 0.001)
    assert np.allclose(small, pose_error(current, near), atol=1e-15)


def test_mode_switch_has_hysteresis_and_no_chatter() -> None:
    pid = TaskSpacePID(switch_threshold=0.03, hysteresis=0.01, blend_time=0.0)
    target = _at(0.0)
    pid.reset(_at(0.1))
    pid.update(_at(0.1), target, 1e-3)
    assert pid.mode == "slow"
    # Error wandering inside the band [threshold, threshold + hysteresis] around the boundary.
    errors = [0.031, 0.029, 0.032, 0.0295, 0.0385, 0.031, 0.0395, 0.0301, 0.0299]
    modes = []
    for err in errors:
        pid.update(_at(err), target, 1e-3)
        modes.append(pid.mode)
    assert modes == ["slow"] + ["fast"] * 8
    assert pid.switches == 1
    # Without blending the fast gain applies at once (kp 8; the integral is off so far out).
    assert pid.update(_at(0.0299), target, 1e-3)[0] == pytest.approx(-8.0 * 0.0299)
    pid.update(_at(0.0405), target, 1e-3)
    assert pid.mode == "slow" and pid.switches == 2
    assert pid.update(_at(0.0405), target, 1e-3)[0] == pytest.approx(-1.5 * 0.0405)


def test_gains_blend_after_a_switch_no_output_step() -> None:
    fast = PIDGains(kp_linear=8.0, kp_angular=8.0)
    pid = TaskSpacePID(fast=fast, switch_threshold=0.03, blend_time=0.1)
    target = _at(0.0)
    pid.reset(_at(0.0301))
    v_before = pid.update(_at(0.0301), target, 1e-3)[0]
    v_after = pid.update(_at(0.0299), target, 1e-3)[0]
    assert pid.mode == "fast"
    # Without blending the output would jump by (8 - 1.5) * 0.03 = 0.2 m/s.
    assert abs(v_after - v_before) < 0.01
    for _ in range(150):
        v = pid.update(_at(0.0299), target, 1e-3)[0]
    assert v == pytest.approx(-8.0 * 0.0299)


def test_derivative_on_measurement_gives_no_kick_on_target_jump() -> None:
    gains = PIDGains(kp_linear=2.0, kp_angular=2.0, kd_linear=0.5, kd_angular=0.5)
    with_d = TaskSpacePID(slow=gains, fast=gains)
    without_d = TaskSpacePID(
        slow=PIDGains(kp_linear=2.0, kp_angular=2.0), fast=PIDGains(kp_linear=2.0, kp_angular=2.0)
    )
    pose = _at(0.5)
    for pid in (with_d, without_d):
        pid.reset(pose)
        pid.update(pose, _at(0.5), 1e-3)
    jumped = _at(0.45)
    assert np.allclose(with_d.update(pose, jumped, 1e-3), without_d.update(pose, jumped, 1e-3))
    # A moving measurement is damped: TCP moving towards +x gets a -x correction.
    twist = with_d.update(_at(0.5001), jumped, 1e-3)
    assert twist[0] < without_d.update(_at(0.5001), jumped, 1e-3)[0]


def test_integral_anti_windup() -> None:
    gains = PIDGains(
        kp_linear=1.0,
        kp_angular=1.0,
        ki_linear=50.0,
        ki_angular=50.0,
        i_limit_linear=0.004,
        i_limit_angular=0.01,
    )
    pid = TaskSpacePID(slow=gains, fast=gains, max_linear_speed=0.1, integral_zone=0.005)
    target = _at(0.0)
    pid.reset(_at(0.5))
    for _ in range(1000):  # far away and saturated: nothing accumulates
        pid.update(_at(0.5), target, 1e-3)
    assert pid.saturated and np.all(pid._integral == 0.0)
    for _ in range(1000):  # inside the zone: accumulates, clamped at i_limit
        twist = pid.update(_at(0.004), target, 1e-3)
    assert twist[0] == pytest.approx(-0.004 - 0.004)
    pid.reset(_at(0.004))
    assert pid.update(_at(0.004), target, 1e-3)[0] == pytest.approx(-0.004)


def test_invalid_arguments() -> None:
    with pytest.raises(ValueError):
        TaskSpacePID(switch_threshold=0.0)
    with pytest.raises(ValueError):
        TaskSpacePID(max_linear_speed=-1.0)
    with pytest.raises(ValueError):
        TaskSpacePID().update(np.eye(4), np.eye(4), 0.0)


def _rotations(rng: np.random.Generator, n: int) -> list[np.ndarray]:
    out = []
    for _ in range(n):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        out.append(axis_angle(axis, rng.uniform(0.0, np.pi)))
    return out


@pytest.mark.parametrize(
    "angles",
    [
        "random",
        [0.0, 1e-9, 1e-6, 9.9e-5, 1.01e-4, 1e-3],  # the small-angle series and its edge
        [np.pi - 1.1e-2, np.pi - 0.99e-2, np.pi - 1e-6, np.pi],  # the diagonal formula
    ],
)
def test_compiled_log_map_matches_pinocchio(angles) -> None:
    """The PID's compiled SO(3) log equals Pinocchio's ``log3`` across the angle range."""
    import pinocchio as pin

    from pbd.control.pid_kernel import log3

    rng = np.random.default_rng(3)
    if angles == "random":
        rotations = _rotations(rng, 500)
    else:
        axes = [a / np.linalg.norm(a) for a in rng.normal(size=(8, 3))]
        rotations = [axis_angle(axis, angle) for axis in axes for angle in angles]
    out = np.empty(3)
    for r in rotations:
        r = np.ascontiguousarray(r)
        log3(r, out)
        expected = pin.log3(r)
        if np.linalg.norm(expected) > np.pi - 1e-6:  # at pi, n and -n are the same rotation
            angle = np.linalg.norm(out)
            assert np.allclose(axis_angle(out / angle, angle), r, atol=1e-9)
        else:
            assert np.allclose(out, expected, rtol=1e-9, atol=1e-12), (r, out, expected)
