"""Byte-level tests of CRCs, COBS, the pbd frame format and the message bodies."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from pbd.devices import cobs
from pbd.devices.calibration import TactileCalibration, TareStore
from pbd.devices.crc import crc16_ccitt, crc16_modbus
from pbd.devices.haptic import HapticLayout, Pattern, default_layout
from pbd.devices.protocol import (
    Ack,
    DeviceInfo,
    DeviceKind,
    FrameDecoder,
    MsgType,
    ProtocolError,
    Status,
    decode_sample,
    encode_frame,
    encode_sample,
)
from pbd.devices.sim.tactile import make_transducer


def test_crc_check_values():
    assert crc16_ccitt(b"123456789") == 0x29B1
    assert crc16_modbus(b"123456789") == 0x4B37


@pytest.mark.parametrize(
    ("raw", "encoded"),
    [
        (b"", b"\x01"),
        (b"\x00", b"\x01\x01"),
        (b"\x00\x00", b"\x01\x01\x01"),
        (b"\x11\x22\x00\x33", b"\x03\x11\x22\x02\x33"),
        (b"\x11\x00\x00\x00", b"\x02\x11\x01\x01\x01"),
        (bytes(range(1, 255)), b"\xff" + bytes(range(1, 255))),
        (bytes(range(1, 256)), b"\xff" + bytes(range(1, 255)) + b"\x02\xff"),
    ],
)
def test_cobs_known_vectors(raw, encoded):
    assert cobs.encode(raw) == encoded
    assert cobs.decode(encoded) == raw


@given(st.binary(max_size=1200))
def test_cobs_round_trip_has_no_zero_and_bounded_overhead(data):
    enc = cobs.encode(data)
    assert 0 not in enc
    assert len(enc) <= len(data) + len(data) // 254 + 1
    assert cobs.decode(enc) == data


@pytest.mark.parametrize("bad", [b"\x05\x11\x22", b"\x03\x00\x11", b"\x00"])
def test_cobs_rejects_malformed(bad):
    with pytest.raises(cobs.CobsError):
        cobs.decode(bad)


@given(
    st.integers(0, 255),
    st.integers(0, 2**32 - 1),
    st.integers(0, 2**64 - 1),
    st.binary(max_size=300),
)
def test_frame_round_trip(msg_type, seq, t_us, body):
    frame = encode_frame(msg_type, seq, t_us, body)
    assert frame[0] == 0 and frame[-1] == 0 and 0 not in frame[1:-1]
    (msg,) = FrameDecoder().feed(frame)
    assert (msg.type, msg.seq, msg.device_time_us, msg.body) == (msg_type, seq, t_us, body)


def test_decoder_counts_crc_error_and_keeps_neighbours():
    good1 = encode_frame(MsgType.SAMPLE, 1, 10, b"abc")
    bad = bytearray(encode_frame(MsgType.SAMPLE, 2, 20, b"abc"))
    bad[8] ^= 0x01 if bad[8] not in (0x00, 0x01) else 0x02
    good3 = encode_frame(MsgType.SAMPLE, 3, 30, b"abc")
    dec = FrameDecoder()
    msgs = dec.feed(good1 + bytes(bad) + good3)
    assert [m.seq for m in msgs] == [1, 3]
    assert dec.stats.crc_errors + dec.stats.framing_errors == 1
    assert dec.stats.resyncs == 1


def test_decoder_survives_garbage_and_split_delivery():
    rng = np.random.default_rng(1)
    frames = [
        encode_frame(MsgType.SAMPLE, i, i, bytes(rng.integers(0, 256, 40, dtype=np.uint8)))
        for i in range(1, 51)
    ]
    stream = bytearray()
    for i, f in enumerate(frames):
        stream += f
        if i % 7 == 3:
            stream += bytes(rng.integers(0, 256, 33, dtype=np.uint8))
    dec = FrameDecoder()
    got = []
    for start in range(0, len(stream), 13):
        got += dec.feed(bytes(stream[start : start + 13]))
    assert [m.seq for m in got] == list(range(1, 51))
    assert dec.stats.resyncs >= 7


def test_decoder_truncated_frame_and_runaway_noise_are_bounded():
    dec = FrameDecoder()
    f = encode_frame(MsgType.ACK, 5, 0, b"\x01\x00")
    assert dec.feed(f[: len(f) // 2] + b"\x00") == []
    assert dec.stats.resyncs == 1
    dec.feed(b"\x7f" * 10000)
    assert dec.stats.bytes_discarded > 5000
    (msg,) = dec.feed(b"\x00" + f)
    assert msg.seq == 5


def test_decoder_rejects_other_protocol_version():
    f = bytearray(cobs.decode(encode_frame(MsgType.ACK, 1, 0)[1:-1]))
    f[0] = 9
    from pbd.devices.protocol import CRC

    f[-2:] = CRC.pack(crc16_ccitt(bytes(f[:-2])))
    dec = FrameDecoder()
    assert dec.feed(b"\x00" + cobs.encode(bytes(f)) + b"\x00") == []
    assert dec.stats.framing_errors == 1


def test_info_ack_sample_bodies_round_trip():
    info = DeviceInfo(DeviceKind.TACTILE, "M", "S-1", "1.0", "TX-9", 16)
    assert DeviceInfo.decode(info.encode()) == info
    with pytest.raises(ProtocolError):
        DeviceInfo.decode(info.encode()[:-1])
    counts = np.arange(16, dtype=np.uint16) * 1000
    flags, illum, back = decode_sample(encode_sample(0x0102, 0.25, counts))
    assert flags == 0x0102 and illum == 0.25 and np.array_equal(back, counts)
    with pytest.raises(ProtocolError):
        decode_sample(encode_sample(0, 0.0, counts)[:-1])
    msg = FrameDecoder().feed(encode_frame(MsgType.ACK, 7, 99, Ack.encode_body(0x11, Status.OK)))
    ack = Ack.from_message(msg[0])
    assert (ack.acked_type, ack.status, ack.seq, ack.device_time_us) == (0x11, Status.OK, 7, 99)


def test_calibration_round_trip_and_conversion():
    cal = make_transducer("TX-42", seed=3)
    back = TactileCalibration.decode(cal.encode())
    assert back.transducer_serial == "TX-42" and back.channels == 16
    np.testing.assert_allclose(back.gain_pa_per_count, cal.gain_pa_per_count, rtol=1e-6)
    p = np.linspace(0, 2e5, 16)
    np.testing.assert_allclose(back.to_pascal(back.to_counts(p)), p, atol=1e-6)
    with pytest.raises(ProtocolError):
        TactileCalibration.decode(cal.encode()[:-2])


def test_tare_store_is_keyed_and_persists(tmp_path):
    path = tmp_path / "tare.json"
    store = TareStore(path)
    store.set("TX-1", np.ones(4))
    assert TareStore(path).get("TX-1").tolist() == [1, 1, 1, 1]
    assert TareStore(path).get("TX-2") is None
    store.set("TX-1", None)
    assert TareStore(path).get("TX-1") is None


def test_layout_and_pattern_round_trip():
    layout = default_layout()
    back = HapticLayout.decode(layout.encode())
    np.testing.assert_allclose(back.directions, layout.directions, atol=1e-4)
    p = Pattern(7, [0.0, 0.5, 1.0], carrier_hz=200, step_s=0.004, repeat=3)
    q = Pattern.decode(p.encode())
    assert (q.pattern_id, q.carrier_hz, q.step_s, q.repeat) == (7, 200, 0.004, 3)
    np.testing.assert_allclose(q.envelope, p.envelope, atol=1 / 255)
    for bad in (
        dict(envelope=[]),
        dict(envelope=[1.5]),
        dict(carrier_hz=5),
        dict(step_s=1.0),
        dict(pattern_id=300),
    ):
        kwargs = dict(pattern_id=1, envelope=[0.5]) | bad
        with pytest.raises(ValueError):
            Pattern(**kwargs)
