"""The pairing secret and signed datagrams (pbd.auth): what authenticates and what does not."""

from __future__ import annotations

import stat
import time

import pytest

from pbd.auth import (
    HEADER_BYTES,
    MAX_MESSAGE_BYTES,
    AuthError,
    MessageSigner,
    MessageVerifier,
    SessionSecret,
    is_loopback,
    load_or_create,
    sign,
)


def test_a_token_is_128_random_bits_typed_in_any_form() -> None:
    a, b = SessionSecret.generate(), SessionSecret.generate()
    assert a != b and len(a.token) == 26
    code = a.pairing_code
    assert code.count("-") == 6 and code.isupper()
    assert SessionSecret.parse(code) == a
    assert SessionSecret.parse(f" {code.lower()} ") == a
    assert a.matches(code) and a.matches(a.token)
    assert not a.matches(b.token) and not a.matches(None) and not a.matches("")
    assert a.token not in repr(a)
    for bad in ("", "abc", a.token[:-2], a.token + "aaaa", "1" * 26):
        with pytest.raises(AuthError):
            SessionSecret.parse(bad)


def test_token_file_is_created_private_and_read_back(tmp_path) -> None:
    path = tmp_path / "token"
    secret, created = load_or_create(path)
    assert created and stat.S_IMODE(path.stat().st_mode) == 0o600
    again, created = load_or_create(path)
    assert again == secret and not created
    path.write_text("not a token\n")
    with pytest.raises(AuthError, match="not a pairing token"):
        load_or_create(path)


def test_signed_datagrams_open_once_in_order() -> None:
    secret = SessionSecret.generate()
    signer = MessageSigner(secret, first_seq=100)
    verifier = MessageVerifier(secret)
    first, second = signer.sign(b'{"a": 1}'), signer.sign(b'{"a": 2}')
    assert verifier.open(second) == b'{"a": 2}'
    with pytest.raises(AuthError) as exc:
        verifier.open(first)  # older than the last accepted: stale
    assert exc.value.kind == "replayed"
    with pytest.raises(AuthError) as exc:
        verifier.open(second)  # the same again: a replay
    assert exc.value.kind == "replayed"
    assert verifier.last_seq == 102


@pytest.mark.parametrize(
    "mangle, kind",
    [
        (lambda d: d[:-1] + bytes([d[-1] ^ 1]), "unauthenticated"),  # payload tampered
        (lambda d: d[:4] + (2**63).to_bytes(8, "big") + d[12:], "unauthenticated"),  # seq raised
        (lambda d: d[HEADER_BYTES:], "unauthenticated"),  # the bare JSON, unsigned
        (lambda d: b"PBD1", "unauthenticated"),  # truncated
        (lambda d: d + b" " * MAX_MESSAGE_BYTES, "malformed"),  # oversize: refused before hashing
    ],
)
def test_tampered_or_unsigned_datagrams_do_not_open(mangle, kind) -> None:
    secret = SessionSecret.generate()
    verifier = MessageVerifier(secret)
    good = MessageSigner(secret).sign(b'{"x": 1}')
    with pytest.raises(AuthError) as exc:
        verifier.open(mangle(good))
    assert exc.value.kind == kind
    assert verifier.open(good) == b'{"x": 1}'  # a refused datagram does not move the mark


def test_another_secret_does_not_open() -> None:
    verifier = MessageVerifier(SessionSecret.generate())
    with pytest.raises(AuthError, match="wrong HMAC"):
        verifier.open(sign(SessionSecret.generate().key, 1, b"{}"))


def test_a_restarted_sender_keeps_counting_up() -> None:
    secret = SessionSecret.generate()
    verifier = MessageVerifier(secret)
    verifier.open(MessageSigner(secret).sign(b"{}"))
    time.sleep(0.002)  # a restart takes longer than this
    verifier.open(MessageSigner(secret).sign(b"{}"))  # a new signer starts at the clock


def test_loopback_addresses() -> None:
    assert all(map(is_loopback, ("127.0.0.1", "127.1.2.3", "::1", "localhost")))
    assert not any(map(is_loopback, ("0.0.0.0", "192.168.1.5", "::", "example")))
