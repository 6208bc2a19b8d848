"""Authenticated pose streams: only the paired sender moves the robot, over UDP and WebSocket.

Everything on loopback. The attacks are the ones a machine on the same LAN
can mount: unsigned datagrams, datagrams signed with another secret,
replays of captured datagrams and tampered ones; WebSocket connections
without the token or with a wrong one.
"""

from __future__ import annotations

import json
import socket
import ssl
import subprocess
import time

import numpy as np
import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from pbd import geometry
from pbd.auth import MessageSigner, SessionSecret
from pbd.teach.session import TeachSession
from pbd.teach.sources import (
    CLOSE_REASON,
    CLOSE_UNAUTHENTICATED,
    ScriptSource,
    TeleopSample,
    UdpPoseSource,
    WebSocketPoseSource,
    stream_message,
    tls_context,
)

from .helpers import TAUGHT_GRASP, copy_examples, sim_cell, tray_demo


def _wait(predicate, timeout: float = 2.0) -> None:
    end = time.monotonic() + timeout
    while not predicate() and time.monotonic() < end:
        time.sleep(0.001)


def _shifted(pose: np.ndarray, dz: float) -> np.ndarray:
    out = pose.copy()
    out[2, 3] += dz
    return out


class AttackedRelay:
    """A teleop source: each sample of a script goes out as a signed datagram over loopback,
    with an unsigned, a wrongly signed, a tampered and a replayed datagram around it that would
    push the TCP 3 cm down and close the gripper if any of them were taken."""

    def __init__(self, script: ScriptSource, udp: UdpPoseSource, secret: SessionSecret) -> None:
        self.script, self.udp = script, udp
        self.signer = MessageSigner(secret)
        self.intruder = MessageSigner(SessionSecret.generate())
        self.tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.previous: bytes | None = None
        self.sent = 0

    @property
    def finished(self) -> bool:
        return self.script.finished

    def read(self) -> TeleopSample | None:
        sample = self.script.read()
        if sample is not None:
            evil = (_shifted(sample.pose, -0.03), True, sample.stamp + 1e-3, ["close"])
            good = stream_message(sample.pose, sample.engaged, sample.stamp, sample.buttons,
                                  signer=self.signer)  # fmt: skip
            attacks = [stream_message(*evil), stream_message(*evil, signer=self.intruder)]
            attacks.append(good[:44] + stream_message(*evil))  # a good tag on another payload
            if self.previous is not None:
                attacks.append(self.previous)
            for data in [*attacks, good]:
                self.tx.sendto(data, self.udp.address)
            self.sent += len(attacks) + 1
            self.previous = good
        # Loopback loses nothing, but the source's reader thread may be seconds late on a
        # loaded machine: wait for it to take in every datagram sent (a 2 s bound was too
        # short beside two busy cores: the save's sample came after the session moved on).
        assert self.udp.inbox.wait_handled(self.sent, 60.0), "datagrams not taken in"
        return self.udp.read()

    def close(self) -> None:
        self.tx.close()


@pytest.fixture(scope="module")
def signed_teaching(tmp_path_factory):
    """The grasp demonstration driven through an authenticated UDP source under attack."""
    examples = copy_examples(tmp_path_factory.mktemp("signed"))
    library = examples / "objects" / "trays.json"
    cell, objects = sim_cell(examples)
    secret = SessionSecret.generate()
    udp = UdpPoseSource("127.0.0.1", 0, secret=secret)
    try:
        script = tray_demo(cell, place=False)
        relay = AttackedRelay(ScriptSource(script.lines, cell.clock.now), udp, secret)
        session = TeachSession(cell, objects, relay, library=library)
        session.run_until(lambda: relay.finished, script.t + 1.0)
        relay.close()
    finally:
        udp.close()
        cell.close()
    return session, udp.stats, library


def test_a_signed_stream_under_attack_teaches_as_before(signed_teaching) -> None:
    session, _, library = signed_teaching
    assert session.missing() == ["pre_place", "place", "post_place"]
    kinds = [e.kind for e in session.events]
    assert "saved" in kinds and "refused" not in kinds and "jump_rejected" not in kinds
    entry = next(o for o in json.loads(library.read_text())["objects"] if o["name"] == "wafer_tray")
    for name, demonstrated in TAUGHT_GRASP.items():
        p = entry["grasp"][name]["position"]
        assert np.allclose([p["x"], p["y"], p["z"]], demonstrated[:3, 3], atol=1e-3), name


def test_every_attack_was_dropped_and_counted(signed_teaching) -> None:
    _, stats, _ = signed_teaching
    samples = stats.received // 5 + 1  # 4 attacks per sample but the first (3), plus the sample
    assert stats.unauthenticated == 3 * samples
    assert stats.replayed == samples - 1
    assert stats.malformed == 0 and stats.out_of_order == 0
    assert stats.senders and all(s.startswith("127.0.0.1:") for s in stats.senders)


# ------------------------------------------------------------------ nothing moves
@pytest.fixture
def cell_session(tmp_path):
    examples = copy_examples(tmp_path)
    cell, objects = sim_cell(examples)
    yield cell, objects
    cell.close()


def _run(session: TeachSession, seconds: float, before_tick) -> None:
    for _ in range(round(seconds / session.options.tick_s)):
        before_tick()
        session.tick()


def test_bad_datagrams_move_nothing(cell_session) -> None:
    cell, objects = cell_session
    secret = SessionSecret.generate()
    udp = UdpPoseSource("127.0.0.1", 0, secret=secret)
    session = TeachSession(cell, objects, udp)
    tcp0, width0 = cell.arm.tcp_pose(), cell.gripper.status().width_m
    signer, intruder = MessageSigner(secret), MessageSigner(SessionSecret.generate())
    captured = stream_message(np.eye(4), True, 0.0, ["perceive"], signer=signer)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    step = [0]

    def attack() -> None:
        step[0] += 1
        pose = geometry.transform(translation=(0.002 * step[0], 0.0, -0.001 * step[0]))
        msg = (pose, True, float(step[0]), ["close"])
        for data in (
            stream_message(*msg),
            stream_message(*msg, signer=intruder),
            captured[:44] + stream_message(*msg),
            captured,
        ):
            tx.sendto(data, udp.address)

    tx.sendto(captured, udp.address)  # the one real datagram (the clutch engages), captured
    try:
        time.sleep(0.05)
        session.tick()
        assert session.last_sample is not None and session.teleop.engaged
        _run(session, 1.0, attack)
        time.sleep(0.05)
        session.tick()
    finally:
        tx.close()
        udp.close()
    assert udp.stats.received == 1 + 4 * step[0]
    assert session.last_sample.stamp == 0.0  # the real one; nothing after it was taken
    assert [e.kind for e in session.events].count("perceive") == 1  # replays did not repeat it
    moved = np.linalg.norm(cell.arm.tcp_pose()[:3, 3] - tcp0[:3, 3])
    assert moved < 2e-4, f"the TCP moved {moved * 1000:.2f} mm"
    assert session.teleop.mode == "hold"
    assert cell.gripper.status().width_m == pytest.approx(width0, abs=1e-4)
    assert udp.stats.unauthenticated == 3 * step[0] and udp.stats.replayed == step[0]


def _closed_with(ws) -> tuple[int, str]:
    with pytest.raises(ConnectionClosed) as exc:
        for _ in range(100):
            ws.send(stream_message(np.eye(4), True, time.monotonic(), ["close"]))
            time.sleep(0.01)
    return exc.value.rcvd.code, exc.value.rcvd.reason


def test_websocket_without_the_token_is_closed_with_a_reason(cell_session) -> None:
    cell, objects = cell_session
    secret = SessionSecret.generate()
    src = WebSocketPoseSource("127.0.0.1", 0, secret=secret)
    session = TeachSession(cell, objects, src)
    host, port = src.address
    tcp0 = cell.arm.tcp_pose()
    try:
        for url, headers in (
            (f"ws://{host}:{port}/", None),
            (f"ws://{host}:{port}/?token={SessionSecret.generate().token}", None),
            (f"ws://{host}:{port}/?code={secret.token}", None),
            (f"ws://{host}:{port}/", {"Authorization": "Basic " + secret.token}),
        ):
            with connect(url, additional_headers=headers, open_timeout=5) as ws:
                assert _closed_with(ws) == (CLOSE_UNAUTHENTICATED, CLOSE_REASON)
            _run(session, 0.1, lambda: None)
        assert src.stats.unauthenticated == 4 and src.read() is None
        assert np.linalg.norm(cell.arm.tcp_pose()[:3, 3] - tcp0[:3, 3]) < 2e-4
        # the paired client, by URL and by header: its samples arrive
        for url, headers in (
            (f"ws://{host}:{port}/?token={secret.pairing_code}", None),
            (f"ws://{host}:{port}/", {"Authorization": f"Bearer {secret.token}"}),
        ):
            with connect(url, additional_headers=headers, open_timeout=5) as ws:
                ws.send(stream_message(np.eye(4), True, time.monotonic(), ["perceive"]))
                _wait(lambda: src.stats.senders)
                _wait(lambda: src.inbox._latest is not None)
            sample = src.read()
            assert sample is not None and sample.buttons == {"perceive"}
    finally:
        src.close()


def _self_signed(tmp_path):
    cert, key = tmp_path / "cert.pem", tmp_path / "key.pem"
    try:
        subprocess.run(
            ["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "1",
             "-subj", "/CN=127.0.0.1", "-addext", "subjectAltName=IP:127.0.0.1",
             "-keyout", str(key), "-out", str(cert)],
            check=True, capture_output=True, timeout=60,
        )  # fmt: skip
    except (OSError, subprocess.CalledProcessError) as exc:
        pytest.skip(f"openssl cannot make a test certificate: {exc}")
    return cert, key


def test_wss_with_a_certificate(tmp_path) -> None:
    cert, key = _self_signed(tmp_path)
    secret = SessionSecret.generate()
    src = WebSocketPoseSource.from_url(
        "wss://127.0.0.1:0", secret=secret, ssl_context=tls_context(cert, key)
    )
    host, port = src.address
    client_tls = ssl.create_default_context(cafile=str(cert))
    try:
        assert src.scheme == "wss"
        with connect(
            f"wss://{host}:{port}/?token={secret.token}", ssl=client_tls, open_timeout=30
        ) as ws:
            ws.send(stream_message(np.eye(4), True, 1.0))
            _wait(lambda: src.inbox._latest is not None)
        assert src.read() is not None
        with pytest.raises(Exception):  # noqa: B017 - plain ws:// to a TLS server fails the handshake
            connect(f"ws://{host}:{port}/?token={secret.token}", open_timeout=5).close()
        with connect(f"wss://{host}:{port}/", ssl=client_tls, open_timeout=30) as ws:
            assert _closed_with(ws) == (CLOSE_UNAUTHENTICATED, CLOSE_REASON)
    finally:
        src.close()
