"""Control multiplexer: priorities, timeout -> hold, smooth switches, safety limits."""

from __future__ import annotations

import numpy as np
import pytest

from pbd.control.multiplexer import ControlMultiplexer, MuxEvent, SourceKind
from pbd.control.safety import SafetyLimits
from pbd.geometry import transform

DT = 1e-3


def _pose(x: float, y: float = 0.0, z: float = 0.5) -> np.ndarray:
    return transform(None, (x, y, z))


def _mux(**kw) -> tuple[ControlMultiplexer, list[MuxEvent]]:
    events: list[MuxEvent] = []
    mux = ControlMultiplexer(on_event=events.append, **kw)
    mux.add_source("teleop", SourceKind.TELEOPERATION, priority=10, relative=True)
    mux.add_source("auto", SourceKind.AUTONOMOUS, priority=5)
    return mux, events


def test_priority_timeout_and_hold_with_events() -> None:
    mux, events = _mux(timeout=0.05)
    pose = _pose(0.4)
    mux.submit_twist("auto", [0.1, 0, 0, 0, 0, 0], 0.0)
    mux.update(0.0, pose, DT)
    assert mux.active == "auto"
    mux.submit_pose("teleop", _pose(0.0), 0.01)
    mux.update(0.01, pose, DT)
    assert mux.active == "teleop"
    # Teleop goes silent; auto keeps sending: auto takes over after the timeout.
    t = 0.01
    while t < 0.2:
        t += DT
        mux.submit_twist("auto", [0.1, 0, 0, 0, 0, 0], t)
        mux.update(t, pose, DT)
    assert mux.active == "auto"
    # Everyone silent: hold.
    for _ in range(100):
        t += DT
        mux.update(t, pose, DT)
    assert mux.active == "hold"
    kinds = [(e.previous, e.current, e.reason) for e in events]
    assert kinds == [
        ("hold", "auto", "priority"),
        ("auto", "teleop", "priority"),
        ("teleop", "auto", "timeout"),
        ("auto", "hold", "timeout"),
    ]
    assert events[2].time == pytest.approx(0.01 + 0.05 + DT, abs=1.5 * DT)


def test_hold_decelerates_within_the_acceleration_limit() -> None:
    limits = SafetyLimits(max_linear_accel=2.0)
    mux, _ = _mux(limits=limits, timeout=0.02)
    pose = _pose(0.4)
    t = 0.0
    out = np.zeros(6)
    for _ in range(300):  # accelerate to 0.2 m/s
        t += DT
        mux.submit_twist("auto", [0.2, 0, 0, 0, 0, 0], t)
        new = mux.update(t, pose, DT)
        assert np.linalg.norm(new[:3] - out[:3]) <= 2.0 * DT + 1e-12
        out = new
    assert out[0] == pytest.approx(0.2)
    speeds = []
    for _ in range(300):  # silence: timeout, then a ramp down to zero
        t += DT
        new = mux.update(t, pose, DT)
        assert np.linalg.norm(new[:3] - out[:3]) <= 2.0 * DT + 1e-12
        out = new
        speeds.append(out[0])
    assert mux.active == "hold" and out[0] == 0.0
    assert np.all(np.diff(speeds) <= 1e-12)  # monotone deceleration


def test_relative_source_starts_from_the_current_pose() -> None:
    mux, _ = _mux()
    tcp = _pose(0.5, 0.1, 0.4)
    device = _pose(-3.0, 2.0, 1.0)  # the handheld controller is somewhere else entirely
    mux.submit_pose("teleop", device, 0.0)
    twist = mux.update(0.0, tcp, DT)
    assert np.allclose(twist, 0.0)  # no jump towards the device's absolute pose
    # Moving the device by 1 cm along y moves the TCP target by 1 cm along y.
    mux.submit_pose("teleop", device @ transform(None, (0.0, 0.01, 0.0)), DT)
    twist = mux.update(DT, tcp, DT)
    assert twist[1] > 0.0 and abs(twist[0]) < 1e-12 and abs(twist[2]) < 1e-12


def test_speed_limit_and_workspace_box() -> None:
    limits = SafetyLimits(
        workspace_min=(-0.5, -0.5, 0.1),
        workspace_max=(0.5, 0.5, 0.8),
        max_linear_speed=0.2,
        max_linear_accel=1000.0,
    )
    mux, _ = _mux(limits=limits)
    # Too fast: scaled down, direction kept.
    mux.submit_twist("auto", [0.6, 0.8, 0, 0, 0, 0], 0.0)
    out = mux.update(0.0, _pose(0.0), DT)
    assert np.linalg.norm(out[:3]) == pytest.approx(0.2)
    assert out[1] / out[0] == pytest.approx(0.8 / 0.6)
    # Pushing into the +x wall: the TCP brakes and never leaves the box.
    p = np.array([0.3, 0.0, 0.5])
    t = 0.0
    for _ in range(3000):
        t += DT
        mux.submit_twist("auto", [0.2, 0, 0, 0, 0, 0], t)
        v = mux.update(t, transform(None, p), DT)
        p = p + v[:3] * DT
        assert p[0] <= 0.5
    assert p[0] == pytest.approx(0.5, abs=1e-3)
    # Moving away from the wall is allowed.
    mux.submit_twist("auto", [-0.1, 0, 0, 0, 0, 0], t + DT)
    assert mux.update(t + DT, transform(None, p), DT)[0] < 0.0


def test_stop_is_latched_and_controlled() -> None:
    mux, events = _mux(limits=SafetyLimits(max_linear_accel=1.0), timeout=1.0)
    pose = _pose(0.3)
    t = 0.0
    for _ in range(250):
        t += DT
        mux.submit_twist("auto", [0.2, 0, 0, 0, 0, 0], t)
        out = mux.update(t, pose, DT)
    mux.stop(t, "operator")
    assert mux.stopped
    for _ in range(150):
        t += DT
        mux.submit_twist("auto", [0.2, 0, 0, 0, 0, 0], t)
        new = mux.update(t, pose, DT)
        assert new[0] <= out[0] and out[0] - new[0] <= 1.0 * DT + 1e-12
        out = new
    assert mux.active == "hold" and out[0] < 0.2
    for _ in range(100):
        t += DT
        out = mux.update(t, pose, DT)
    assert out[0] == 0.0
    mux.resume(t)
    t += DT
    mux.submit_twist("auto", [0.2, 0, 0, 0, 0, 0], t)
    mux.update(t, pose, DT)
    assert mux.active == "auto"
    assert [e.kind for e in events if e.kind != "switch"] == ["stop", "resume"]


def test_release_hands_back_control_at_once() -> None:
    mux, events = _mux(timeout=10.0)
    pose = _pose(0.3)
    mux.submit_twist("teleop", np.zeros(6), 0.0)
    mux.submit_twist("auto", np.zeros(6), 0.0)
    mux.update(0.0, pose, DT)
    assert mux.active == "teleop"
    mux.release("teleop")
    mux.update(DT, pose, DT)
    assert mux.active == "auto" and events[-1].reason == "released"


def test_rejects_bad_configuration() -> None:
    mux, _ = _mux()
    with pytest.raises(ValueError, match="taken"):
        mux.add_source("hold")
    with pytest.raises(ValueError, match="unknown source"):
        mux.submit_twist("nobody", np.zeros(6), 0.0)
    with pytest.raises(ValueError, match="6 finite"):
        mux.submit_twist("auto", [1, 2, 3], 0.0)
    with pytest.raises(ValueError):
        SafetyLimits(workspace_min=(0, 0, 0), workspace_max=(0, 1, 1))
    with pytest.raises(ValueError):
        ControlMultiplexer(timeout=0.0)
