"""The haptic driver against the firmware emulator over a real pty."""

from __future__ import annotations

import numpy as np
import pytest
from devices_helpers import wait_for
from hypothesis import given, settings
from hypothesis import strategies as st

from pbd.devices import DeviceError
from pbd.devices.haptic import (
    ContactRenderer,
    HapticController,
    Pattern,
    default_layout,
    direction_weights,
)
from pbd.devices.sim.haptic import HapticSimulator


@pytest.fixture
def rig():
    sim = HapticSimulator(memory_bytes=64, max_patterns=4)
    url = sim.serve("pty")
    controller = HapticController.open(url)
    yield sim, controller
    controller.close()
    sim.stop()


def test_info_and_layout_come_from_the_device(rig):
    sim, h = rig
    assert h.info.model == "PBD-HAP8" and h.info.channels == 8
    np.testing.assert_allclose(h.layout.directions, sim.layout.directions, atol=1e-4)


def test_upload_and_play_on_a_mask(rig):
    sim, h = rig
    ack = h.upload_pattern(Pattern(2, [1.0, 0.5], step_s=0.05, repeat=1))
    assert ack.device_time_us > 0 and ack.latency_s > 0
    assert sim.patterns[2].envelope[1] == pytest.approx(0.5, abs=1 / 255)
    start = h.play(2, mask=0b1001, intensity=0.6)
    t0 = start.device_time_us * 1e-6
    amps = sim.amplitudes(t0 + 0.01)
    np.testing.assert_allclose(amps, [0.6, 0, 0, 0.6, 0, 0, 0, 0], atol=0.01)
    np.testing.assert_allclose(sim.amplitudes(t0 + 0.07)[[0, 3]], 0.3, atol=0.01)
    assert not sim.amplitudes(t0 + 0.2).any()
    assert h.latency.count == 2


def test_play_toward_a_direction_uses_the_aligned_actuators(rig):
    sim, h = rig
    h.upload_pattern(Pattern(1, [1.0], repeat=0))
    toward = h.layout.directions[5]
    ack = h.play_direction(1, toward, intensity=1.0)
    amps = sim.amplitudes(ack.device_time_us * 1e-6 + 0.01)
    assert amps.argmax() == 5 and amps[5] == pytest.approx(1.0)
    assert amps[2] == 0.0
    h.stop(mask=1 << 5)
    assert sim.amplitudes()[5] == 0.0
    with pytest.raises(ValueError):
        h.play_direction(1, [0, 0, 0])


def test_device_refusals_raise(rig):
    _sim, h = rig
    with pytest.raises(DeviceError, match="NO_SUCH_PATTERN"):
        h.play(99)
    h.upload_pattern(Pattern(1, [0.5] * 60))
    with pytest.raises(DeviceError, match="MEMORY_FULL"):
        h.upload_pattern(Pattern(2, [0.5] * 10))
    h.upload_pattern(Pattern(1, [0.5] * 10))


def test_streaming_path_sustains_200hz_per_actuator(rig):
    sim, h = rig
    for i in range(100):
        h.stream(np.full(8, (i % 10) / 10))
    wait_for(lambda: h.stream_acks == 100, what="100 stream ACKs")
    assert sim.stream_updates == 100 and h.stream_errors == 0
    np.testing.assert_allclose(sim.amplitudes(), 0.9, atol=1 / 255)
    with pytest.raises(ValueError):
        h.stream(np.zeros(3))


def test_stream_watchdog_silences_a_quiet_host(rig):
    sim, h = rig
    h.stream(np.full(8, 1.0))
    wait_for(lambda: h.stream_acks == 1, what="ACK")
    assert sim.amplitudes().min() == pytest.approx(1.0)
    assert not sim.amplitudes(sim.clock() + 0.2).any()


def test_render_contact_streams_the_rendering(rig):
    sim, h = rig
    rendering = h.render_contact([0.0, 0.0, -8.0])
    wait_for(lambda: h.stream_acks == 1, what="ACK")
    np.testing.assert_allclose(sim.amplitudes(), rendering.amplitudes, atol=1 / 255)
    down = h.layout.directions[:, 2] < 0
    assert rendering.amplitudes[down].min() > 0 and not rendering.amplitudes[~down].any()


def test_patterns_are_restored_after_reconnect():
    sim = HapticSimulator()
    url = sim.serve("tcp://127.0.0.1:0")
    try:
        with HapticController(url) as h:
            h.upload_pattern(Pattern(4, [0.7]))
            sim.patterns.clear()
            sim.server.disconnect()
            wait_for(lambda: 4 in sim.patterns, what="pattern re-upload")
            h.play(4)
    finally:
        sim.stop()


def test_renderer_basics():
    r = ContactRenderer(default_layout(), threshold_n=0.5, saturation_n=10.0)
    zero = r.render([0.1, 0, 0])
    assert zero.intensity == 0 and zero.mask == 0 and not zero.amplitudes.any()
    full = r.render([0, 0, 50.0])
    assert full.intensity == 1.0
    with pytest.raises(ValueError):
        r.render([np.nan, 0, 0])


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-30, 30), min_size=3, max_size=3), st.floats(1.0, 3.0))
def test_renderer_properties(force, scale):
    r = ContactRenderer(default_layout())
    a = r.render(force)
    assert 0.0 <= a.intensity <= 1.0
    assert np.all((a.amplitudes >= 0) & (a.amplitudes <= a.intensity + 1e-12))
    bigger = r.render(np.asarray(force) * scale)
    assert bigger.intensity >= a.intensity - 1e-12
    if a.intensity > 0:
        dirs = default_layout().directions
        along = dirs @ np.asarray(force)
        # the strongest actuator faces the force (ties between equally facing ones allowed)
        assert along[a.amplitudes.argmax()] >= along.max() - 1e-9 * np.linalg.norm(force)
        assert a.mask == sum(1 << i for i in np.flatnonzero(a.amplitudes))


def test_direction_weights_peak_at_one():
    dirs = default_layout().directions
    w = direction_weights(dirs, dirs[3])
    assert w[3] == pytest.approx(1.0) and w.max() == pytest.approx(1.0)
    assert not direction_weights(dirs, np.zeros(3)).any()
