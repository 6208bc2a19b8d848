"""The tactile driver against the firmware emulator over real ptys and sockets."""

from __future__ import annotations

import numpy as np
import pytest
from devices_helpers import halt_and_drain, wait_for

from pbd.devices import DeviceError, DeviceState, DeviceTimeout
from pbd.devices.calibration import TareStore
from pbd.devices.link import open_device
from pbd.devices.protocol import MsgType, TactileFlag, encode_frame
from pbd.devices.sim.haptic import HapticSimulator
from pbd.devices.sim.tactile import TactileSimulator, make_transducer
from pbd.devices.tactile import TactileSensor


class Force:
    """A contact force the test sets while the simulator samples it."""

    def __init__(self, value: float = 0.0) -> None:
        self.value = value

    def __call__(self) -> float:
        return self.value


@pytest.fixture
def rig(request):
    """(simulator, sensor, force) over a pty (or TCP with the 'tcp' param)."""
    where = getattr(request, "param", "pty")
    force = Force()
    sim = TactileSimulator(force, seed=1)
    url = sim.serve(where)
    # A 0.5 s stall timeout (not the default 50 ms): these tests are not about stalls, and
    # on a loaded machine the reader can be descheduled for longer than 50 ms.
    sensor = TactileSensor(url, stall_timeout_s=0.5)
    yield sim, sensor, force
    sensor.close()
    sim.stop()


def test_1khz_stream_has_no_silent_drop(rig):
    sim, sensor, _ = rig
    seqs = []
    sensor.add_callback(lambda s: seqs.append(s.seq))
    sensor.start()
    wait_for(lambda: sensor.stats.frames >= 2500, 10.0, "2.5 s of samples")
    halt_and_drain(sim, sensor)
    st = sensor.stats
    assert st.frames + st.drops == sim.emitted
    assert st.drops == sim.dropped
    assert st.crc_errors == st.framing_errors == 0
    assert len(seqs) == st.frames and seqs == sorted(set(seqs))
    assert seqs[-1] == sim.seq
    w = sensor.window(1.0)
    assert w.count + w.drops == 1000
    assert w.rate_hz == pytest.approx(1000.0, rel=1e-3)


@pytest.mark.parametrize("rig", ["tcp://127.0.0.1:0"], indirect=True)
def test_stream_over_tcp_accounts_every_frame(rig):
    sim, sensor, _ = rig
    sensor.start()
    wait_for(lambda: sensor.stats.frames >= 500, 5.0, "samples")
    halt_and_drain(sim, sensor)
    assert sensor.stats.frames + sensor.stats.drops == sim.emitted


def test_info_calibration_and_pressures(rig):
    sim, sensor, force = rig
    with sensor:
        assert sensor.info.model == "PBD-TAC16"
        assert sensor.info.transducer_serial == "TX-000001"
        assert sensor.calibration.channels == 16
        sensor.tare(0.05)
        force.value = 4.0
        first = sensor.latest().seq
        wait_for(lambda: sensor.latest().seq > first + 150, what="loaded samples")
        w = sensor.window(0.1)
        assert w.mean_force_n == pytest.approx(4.0, abs=0.05)
        expected = sim.pressures_for(4.0)
        np.testing.assert_allclose(w.mean_pa, expected, atol=0.02 * expected.max())
        assert w.peak_pa >= w.peak_min_pa > 0.5 * expected.max()
        s = sensor.latest()
        assert s.pressures_pa.shape == (16,) and s.illumination == 0.5
        assert s.device_time_us > 0 and s.host_time > 0


def test_tare_removes_drift_and_follows_the_transducer(rig):
    sim, sensor, _ = rig
    with sensor:
        sensor.wait_sample()
        wait_for(lambda: sensor.window(0.05).count >= 40, what="samples")
        before = sensor.window(0.05)
        assert before.mean_force_n > 0.1
        assert not sensor.is_tared
        sensor.tare(0.05)
        assert sensor.is_tared
        mark = sensor.latest().seq
        wait_for(lambda: sensor.latest().seq > mark + 60, what="tared samples")
        assert abs(sensor.window(0.05).mean_force_n) < 0.02

        sim.swap_transducer(make_transducer("TX-000002", seed=7))
        wait_for(lambda: sensor.info.transducer_serial == "TX-000002", what="swap noticed")
        assert sensor.stats.transducer_changes == 1
        assert not sensor.is_tared
        wait_for(
            lambda: sensor.latest() is not None and sensor.state == DeviceState.OK,
            what="new transducer samples",
        )
        assert sensor.calibration.transducer_serial == "TX-000002"

        sim.swap_transducer(make_transducer("TX-000001", seed=1))
        wait_for(lambda: sensor.info.transducer_serial == "TX-000001", what="swap back")
        assert sensor.is_tared


def test_crc_errors_are_counted_and_the_lost_frames_reported(rig):
    sim, sensor, _ = rig
    with sensor:
        sensor.wait_sample()
        sim.corrupt_next(3)
        wait_for(lambda: sensor.stats.crc_errors == 3, what="3 CRC errors")
        halt_and_drain(sim, sensor)
        st = sensor.stats
        assert st.drops == 3 and st.resyncs == 3
        assert st.frames + st.drops == sim.emitted


def test_truncated_frames_are_detected(rig):
    sim, sensor, _ = rig
    with sensor:
        sensor.wait_sample()
        sim.truncate_next(2)
        wait_for(lambda: sensor.stats.resyncs == 2, what="2 resyncs")
        halt_and_drain(sim, sensor)
        st = sensor.stats
        assert st.crc_errors + st.framing_errors == 2
        assert st.drops == 2
        assert st.frames + st.drops == sim.emitted


def test_garbage_between_frames_loses_nothing(rig):
    sim, sensor, _ = rig
    rng = np.random.default_rng(5)
    with sensor:
        sensor.wait_sample()
        for _ in range(5):
            sim.server.inject_garbage(bytes(rng.integers(0, 256, 40, dtype=np.uint8)))
            mark = sensor.latest().seq
            wait_for(lambda m=mark: sensor.latest().seq > m + 5, what="stream after garbage")
        halt_and_drain(sim, sensor)
        st = sensor.stats
        assert st.resyncs >= 5
        assert st.drops == 0
        assert st.frames == sim.emitted
        assert sensor.state == DeviceState.OK


def test_stall_is_detected_and_recovered():
    # A stall timeout of 150 ms (not the default 50 ms): the 300 ms stall exceeds it
    # twice over, and a loaded machine's scheduling gaps do not.
    sim = TactileSimulator(Force(), seed=1)
    sensor = TactileSensor(sim.serve("pty"), stall_timeout_s=0.15)
    try:
        _stall_is_detected_and_recovered(sim, sensor)
    finally:
        sensor.close()
        sim.stop()


def _stall_is_detected_and_recovered(sim, sensor):
    states, flags = [], []
    sensor.add_state_callback(lambda state, reason: states.append(state))
    sensor.add_callback(lambda sample: flags.append(sample.flags))
    with sensor:
        sensor.wait_sample()
        sim.server.stall(0.3)
        wait_for(lambda: sensor.state == DeviceState.STALLED, what="stalled state")
        wait_for(lambda: sensor.state == DeviceState.OK, what="recovery")
        halt_and_drain(sim, sensor)
        st = sensor.stats
        assert st.stalls == 1 and st.reconnects == 0
        assert st.drops == sim.dropped > 0
        assert st.frames + st.drops == sim.emitted
    assert states.index(DeviceState.STALLED) < len(states) - 1
    assert sum(1 for f in flags if f & TactileFlag.BUFFER_OVERFLOW) == 1


def test_long_stall_reopens_the_port():
    sim = TactileSimulator(seed=3)
    url = sim.serve("pty")
    sensor = TactileSensor(url, reconnect_after_s=0.1)
    try:
        with sensor:
            sensor.wait_sample()
            sim.server.stall(0.4)
            wait_for(lambda: sensor.stats.reconnects == 1, 5.0, "reconnect after the stall")
            wait_for(lambda: sensor.state == DeviceState.OK, what="ok again")
            halt_and_drain(sim, sensor)
            assert sensor.stats.frames + sensor.stats.drops == sim.emitted
    finally:
        sim.stop()


@pytest.mark.parametrize("rig", ["tcp://127.0.0.1:0"], indirect=True)
def test_disconnect_is_detected_and_reconnected(rig):
    sim, sensor, _ = rig
    states = []
    sensor.add_state_callback(lambda state, reason: states.append(state))
    with sensor:
        sensor.wait_sample()
        sim.server.disconnect()
        wait_for(lambda: DeviceState.DISCONNECTED in states, what="disconnect noticed")
        wait_for(
            lambda: sensor.stats.reconnects == 1 and sensor.state == DeviceState.OK,
            what="reconnected",
        )
        mark = sensor.latest().seq
        wait_for(lambda: sensor.latest().seq > mark + 100, what="stream after reconnect")
        halt_and_drain(sim, sensor)
        st = sensor.stats
        assert st.frames + st.drops == sim.emitted
        assert sim.server.stats.connections == 2


def test_device_fault_flags_set_fault_state(rig):
    sim, sensor, _ = rig
    with sensor:
        sensor.wait_sample()
        sim.set_fault_flags(TactileFlag.ILLUMINATION_FAULT)
        wait_for(lambda: sensor.state == DeviceState.FAULT, what="fault state")
        assert "illumination_fault" in sensor.state_reason
        assert sensor.latest().flags & TactileFlag.ILLUMINATION_FAULT
        sim.set_fault_flags(0)
        wait_for(lambda: sensor.state == DeviceState.OK, what="fault cleared")


def test_over_range_is_flagged(rig):
    _sim, sensor, force = rig
    with sensor:
        force.value = 500.0
        wait_for(
            lambda: sensor.latest() is not None and sensor.latest().flags & TactileFlag.OVER_RANGE,
            what="over-range flag",
        )


def test_illumination_is_commanded(rig):
    sim, sensor, _ = rig
    with sensor:
        sensor.set_illumination(0.8)
        assert sim.illumination == pytest.approx(0.8)
        mark = sensor.wait_sample().seq
        assert sensor.wait_sample(after_seq=mark).illumination == pytest.approx(0.8)
        with pytest.raises(ValueError):
            sensor.set_illumination(2.0)


def test_callback_errors_do_not_stop_the_reader(rig):
    _sim, sensor, _ = rig

    def broken(sample):
        raise RuntimeError("boom")

    sensor.add_callback(broken)
    with sensor:
        wait_for(lambda: sensor.stats.callback_errors > 10, what="callback errors")
        assert sensor.state == DeviceState.OK


def test_tare_store_survives_a_new_driver(rig, tmp_path):
    sim, _, _ = rig
    store = TareStore(tmp_path / "tares.json")
    with TactileSensor(sim.server.url, tare_store=store) as first:
        first.tare(0.03)
    with TactileSensor(sim.server.url, tare_store=TareStore(tmp_path / "tares.json")) as second:
        assert second.is_tared


def test_no_device_times_out_and_wrong_device_is_refused():
    with pytest.raises(DeviceTimeout):
        TactileSensor("loop://", request_timeout_s=0.05).start()
    sim = HapticSimulator()
    url = sim.serve("pty")
    try:
        with pytest.raises(DeviceError):
            TactileSensor(url, request_timeout_s=0.2).start()
    finally:
        sim.stop()


def test_loop_link_carries_frames():
    link = open_device("loop://")
    frame = encode_frame(MsgType.GET_INFO, 3, 0)
    link.write(frame)
    assert link.read_some(0.5) == frame
    assert link.read_some(0.01) == b""
    link.close()
