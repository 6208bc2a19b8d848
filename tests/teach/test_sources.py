"""Input sources: the script format, the UDP/XR stream message, the keyboard."""

from __future__ import annotations

import socket
import time

import numpy as np
import pytest

from pbd import geometry
from pbd.teach.keyboard import KeyboardSource
from pbd.teach.sources import (
    InputError,
    ScriptSource,
    UdpPoseSource,
    WebSocketPoseSource,
    load_script,
    parse_script_line,
    stream_message,
)

POSE = (
    '{"position": {"x": 0.1, "y": 0.0, "z": 0.0}, "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}'
)


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_script_lines_play_on_the_consumers_clock(tmp_path):
    path = tmp_path / "s.jsonl"
    path.write_text(
        "# a comment\n"
        f'{{"t": 0, "pose": {POSE}, "clutch": true}}\n'
        '{"t": 0.5, "delta": {"translation": {"x": 0.01, "y": 0, "z": 0}}}\n'
        '{"t": 0.5, "buttons": ["grasp"]}\n'
        '{"t": 0.6, "delta": {"rotation": {"x": 0, "y": 0, "z": 0.1}}}\n'
        '{"t": 2.0, "clutch": false}\n'
    )
    clock = Clock()
    src = ScriptSource.from_file(path, clock)
    first = src.read()
    assert first.engaged and first.pose[0, 3] == pytest.approx(0.1)
    assert src.read() is None  # nothing new: silence
    clock.t = 0.7
    moved = src.read()  # merged up to the line with the button
    assert moved.buttons == {"grasp"} and moved.pose[0, 3] == pytest.approx(0.11)
    turned = src.read()
    assert not turned.buttons
    assert geometry.rotation_angle(np.eye(3), turned.pose[:3, :3]) == pytest.approx(0.1)
    clock.t = 1.9
    assert src.read() is None  # a gap in the script is a gap in the stream
    clock.t = 2.0
    assert src.read().engaged is False and src.finished


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("not json", "not JSON"),
        ('{"t": -1}', "expected a time >= 0"),
        ('{"t": 0, "speed": 3}', "unknown field(s) speed"),
        (f'{{"t": 0, "pose": {POSE}, "delta": {{}}}}', "pose or delta, not both"),
        ('{"t": 0, "clutch": 1}', "expected true or false"),
        (
            '{"t": 0, "pose": {"position": {"x": 0, "y": 0, "z": 0}, '
            '"orientation": {"x": 0, "y": 0, "z": 0, "w": 2}}}',
            "quaternion norm 2",
        ),
    ],
)
def test_bad_script_lines_name_the_place_and_the_problem(line, message):
    with pytest.raises(InputError, match=r"demo\.jsonl:3") as exc:
        parse_script_line(line, "demo.jsonl:3")
    assert message in str(exc.value)


def test_time_must_not_go_backwards(tmp_path):
    path = tmp_path / "s.jsonl"
    path.write_text('{"t": 1}\n{"t": 0.5}\n')
    with pytest.raises(InputError, match="backwards"):
        load_script(path)


def test_udp_stream_newest_sample_buttons_merged_bad_packets_counted():
    src = UdpPoseSource("127.0.0.1", 0)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        assert src.read() is None
        pose = geometry.transform(geometry.axis_angle((0, 0, 1), 0.3), (0.1, 0.2, 0.3))
        tx.sendto(stream_message(np.eye(4), True, 1.0, ["keyframe"]), src.address)
        tx.sendto(b"{broken", src.address)
        tx.sendto(stream_message(pose, True, 2.0), src.address)
        tx.sendto(stream_message(np.eye(4), True, 1.5), src.address)  # late: reordered
        time.sleep(0.05)
        sample = src.read()
        assert sample.stamp == 2.0 and sample.buttons == {"keyframe"} and sample.engaged
        assert np.allclose(sample.pose, pose, atol=1e-9)
        assert src.stats.malformed == 1 and src.stats.out_of_order == 1
        assert "not UTF-8 JSON" in src.stats.last_error
        assert src.read() is None
    finally:
        tx.close()
        src.close()


def test_udp_url():
    with pytest.raises(InputError):
        UdpPoseSource.from_url("tcp://127.0.0.1:5")
    src = UdpPoseSource.from_url("udp://127.0.0.1:0")
    assert src.address[0] == "127.0.0.1"
    src.close()


def test_keyboard_jogs_in_world_steps_and_reports_buttons():
    clock = Clock()
    kb = KeyboardSource(clock)
    lin, ang = kb.step
    for key in "wwr":
        assert kb.handle_key(key)
    kb.handle_key("j")
    kb.handle_key(" ")
    kb.handle_key("2")
    s = kb.read()
    assert np.allclose(s.pose[:3, 3], (2 * lin, 0, lin))
    assert geometry.rotation_angle(np.eye(3), s.pose[:3, :3]) == pytest.approx(ang)
    assert s.engaged and s.buttons == {"grasp"}
    assert kb.read().buttons == frozenset()  # a press is reported once
    kb.handle_key("+")
    assert kb.step[0] > lin
    assert not kb.handle_key("Z")


def test_websocket_stream_same_message_from_any_client():
    from websockets.sync.client import connect

    src = WebSocketPoseSource("127.0.0.1", 0)
    try:
        host, port = src.address
        pose = geometry.transform(geometry.axis_angle((1, 0, 0), 0.2), (0.3, 0.0, 0.1))
        with connect(f"ws://{host}:{port}") as ws:
            ws.send(stream_message(np.eye(4), False, 1.0, ["perceive"]).decode())
            ws.send(b"[1, 2]")
            ws.send(stream_message(pose, True, 2.0))
            deadline = time.monotonic() + 5.0
            while src.stats.received < 3 and time.monotonic() < deadline:
                time.sleep(0.01)
        sample = src.read()
        assert sample.stamp == 2.0 and sample.engaged and sample.buttons == {"perceive"}
        assert np.allclose(sample.pose, pose, atol=1e-9)
        assert src.stats.malformed == 1 and "expected a JSON object" in src.stats.last_error
        assert src.read() is None
    finally:
        src.close()
    with pytest.raises(InputError):
        WebSocketPoseSource.from_url("ws://localhost")
