"""The pairing secret of a session and the authentication of what arrives over the network.

A teach session or a viewer bound to an address other than loopback creates a
:class:`SessionSecret` (128 random bits). The person pairs a device by typing
its pairing code, scanning its QR code or opening the tokenised URL; the
secret exists only in this process and on the paired devices unless the user
asks for a token file.

- WebSocket clients and browsers present the token itself at connect
  (:meth:`SessionSecret.matches`, constant time).
- UDP datagrams carry an HMAC-SHA256 tag over a sequence number and the
  payload (:func:`sign`, :class:`MessageVerifier`): the key never crosses the
  wire, a tampered datagram fails the tag, a replayed or stale one fails the
  sequence check.

Wire format of a signed datagram (all sizes in bytes)::

    "PBD1" (4) | seq, big-endian unsigned (8) | tag (32) | payload (JSON, as unsigned)
    tag = HMAC-SHA256(key, "PBD1" | seq | payload)

where ``key`` is the token's ASCII text (:attr:`SessionSecret.key`). Pure
standard library, so every package may use it (like ``pbd.geometry``).
"""

from __future__ import annotations

import base64
import hmac
import ipaddress
import os
import secrets
import struct
import time
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

TOKEN_BYTES = 16
"""128 bits: out of reach of guessing over a network, short enough to type."""
MAGIC = b"PBD1"
_SEQ = struct.Struct(">Q")
TAG_BYTES = 32
HEADER_BYTES = len(MAGIC) + _SEQ.size + TAG_BYTES
MAX_MESSAGE_BYTES = 4096
"""A pose sample is ~200 bytes; anything longer is refused before any hashing."""


class AuthError(ValueError):
    """A message or token that does not authenticate; ``kind`` says why."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind
        """``malformed`` (not a signed message), ``unauthenticated`` (bad tag) or ``replayed``."""


def is_loopback(host: str) -> bool:
    """Whether binding ``host`` keeps a server on this machine."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _canonical(text: str) -> str:
    return "".join(c for c in text if c not in "- \t\r\n").lower()


@dataclass(frozen=True)
class SessionSecret:
    """The session's shared secret, as text (lowercase base32, no padding: 26 characters)."""

    token: str

    @classmethod
    def generate(cls) -> SessionSecret:
        raw = secrets.token_bytes(TOKEN_BYTES)
        return cls(base64.b32encode(raw).decode("ascii").rstrip("=").lower())

    @classmethod
    def parse(cls, text: str) -> SessionSecret:
        """A token as typed: case, spaces and dashes do not matter. Raises AuthError."""
        token = _canonical(text)
        try:
            raw = base64.b32decode(token.upper() + "=" * (-len(token) % 8))
        except ValueError:
            raw = b""
        if len(raw) != TOKEN_BYTES:
            raise AuthError("malformed", f"not a pairing token ({TOKEN_BYTES * 8}-bit, base32)")
        return cls(token)

    @property
    def key(self) -> bytes:
        """The HMAC key of signed datagrams: the token's ASCII text."""
        return self.token.encode("ascii")

    @property
    def pairing_code(self) -> str:
        """The token grouped for reading aloud and typing: ``ABCD-EFGH-...``."""
        upper = self.token.upper()
        return "-".join(upper[i : i + 4] for i in range(0, len(upper), 4))

    def matches(self, presented: str | None) -> bool:
        """Whether ``presented`` is this token (in any typed form); constant time."""
        if presented is None:
            return False
        return hmac.compare_digest(_canonical(presented).encode(), self.key)

    def __repr__(self) -> str:  # never print the secret by accident (logs, tracebacks)
        return "SessionSecret(<hidden>)"


def load_or_create(path: Path) -> tuple[SessionSecret, bool]:
    """The secret in ``path``, or a new one written there (mode 0600); (secret, created).

    Raises AuthError when the file holds no valid token, OSError when it cannot be
    read or written.
    """
    try:
        text = path.read_text(encoding="ascii")
    except FileNotFoundError:
        secret = SessionSecret.generate()
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "w", encoding="ascii") as handle:
            handle.write(secret.token + "\n")
        return secret, True
    except UnicodeDecodeError:
        raise AuthError("malformed", f"{path}: not a pairing token file") from None
    try:
        return SessionSecret.parse(text), False
    except AuthError as exc:
        raise AuthError("malformed", f"{path}: {exc}") from None


def presented_token(path: str, headers) -> str | None:
    """The token a WebSocket client presents: ``?token=`` or ``Authorization: Bearer``."""
    tokens = parse_qs(urlsplit(path).query).get("token")
    if tokens:
        return tokens[0]
    auth = headers.get("Authorization", "") if headers is not None else ""
    scheme, _, value = auth.partition(" ")
    return value.strip() if scheme.lower() == "bearer" else None


# ------------------------------------------------------------------ signed datagrams
def _tag(key: bytes, header: bytes, payload: bytes) -> bytes:
    return hmac.digest(key, header + payload, "sha256")


def sign(key: bytes, seq: int, payload: bytes) -> bytes:
    """One signed datagram: magic, sequence number, HMAC-SHA256 tag, payload."""
    header = MAGIC + _SEQ.pack(seq)
    return header + _tag(key, header, payload) + payload


class MessageSigner:
    """Signs a sender's messages with increasing sequence numbers.

    The first number is the wall clock in microseconds, so a sender that
    restarts keeps counting upwards and its datagrams are not taken for
    replays of its earlier life.
    """

    def __init__(self, secret: SessionSecret, first_seq: int | None = None) -> None:
        self.key = secret.key
        self.seq = time.time_ns() // 1000 if first_seq is None else int(first_seq)

    def sign(self, payload: bytes) -> bytes:
        self.seq += 1
        return sign(self.key, self.seq, payload)


class MessageVerifier:
    """Opens signed datagrams: the tag first (constant time), then freshness.

    A datagram is fresh when its sequence number is above every number accepted
    so far, whoever sent it: the address of a UDP datagram proves nothing, so
    one high-water mark per secret is what stops a captured datagram replayed
    from another address. Work per datagram is bounded (size check, one HMAC).
    """

    def __init__(self, secret: SessionSecret) -> None:
        self._key = secret.key
        self.last_seq = -1

    def open(self, data: bytes) -> bytes:
        """The payload of an authentic, fresh datagram; raises AuthError otherwise."""
        if len(data) > MAX_MESSAGE_BYTES:
            raise AuthError("malformed", f"{len(data)} bytes, more than {MAX_MESSAGE_BYTES}")
        if len(data) < HEADER_BYTES or not data.startswith(MAGIC):
            raise AuthError("unauthenticated", "not a signed message (no PBD1 header)")
        header, tag, payload = data[:12], data[12:HEADER_BYTES], data[HEADER_BYTES:]
        if not hmac.compare_digest(tag, _tag(self._key, header, payload)):
            raise AuthError("unauthenticated", "wrong HMAC (tampered, or another secret)")
        seq = _SEQ.unpack_from(header, len(MAGIC))[0]
        if seq <= self.last_seq:
            raise AuthError("replayed", f"sequence {seq} not above {self.last_seq}")
        self.last_seq = seq
        return payload
