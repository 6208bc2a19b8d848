"""The XR page's TLS certificate: self-signed, made once, kept so a headset trusts it once.

WebXR only runs in a secure context, and a headset reaches the page over the LAN,
so the page is served over HTTPS. A user without a certificate of their own
(``--tls-cert/--tls-key``) gets one made on first use and kept beside the token file
(``TOKEN.xr-cert.pem``, ``TOKEN.xr-key.pem``): the headset's browser is told to trust
it once, and every later session serves the same one. Both files are written to a
temporary file and renamed (never half-written); the key is created mode 0600.
"""

from __future__ import annotations

import datetime
import ipaddress
import os
import socket
from pathlib import Path

VALID_DAYS = 825
"""The longest validity some browsers accept for a certificate they are told to trust."""


class CertificateUnavailable(RuntimeError):
    """No certificate can be made here (the package is missing, the folder unwritable)."""


def certificate_paths(token_file: Path) -> tuple[Path, Path]:
    """(certificate, key) kept beside ``token_file``."""
    return (
        token_file.with_name(token_file.name + ".xr-cert.pem"),
        token_file.with_name(token_file.name + ".xr-key.pem"),
    )


def ensure_certificate(cert: Path, key: Path, hosts: list[str]) -> bool:
    """Make a self-signed certificate for ``hosts`` at ``cert``/``key`` unless both exist;
    True when made now. Raises CertificateUnavailable."""
    if cert.is_file() and key.is_file():
        return False
    try:
        from cryptography import x509
        from cryptography.hazmat.primitives import hashes, serialization
        from cryptography.hazmat.primitives.asymmetric import ec
        from cryptography.x509.oid import NameOID
    except ImportError:
        raise CertificateUnavailable(
            "making the page's certificate needs the 'cryptography' package: "
            "pip install -e '.[xr]' (or give --tls-cert and --tls-key)"
        ) from None
    names = _subject_names(hosts)
    private = ec.generate_private_key(ec.SECP256R1())
    subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "pbd XR page")])
    now = datetime.datetime.now(datetime.timezone.utc)
    alt = [x509.IPAddress(ipaddress.ip_address(n)) if _is_ip(n) else x509.DNSName(n) for n in names]
    certificate = (
        x509.CertificateBuilder()
        .subject_name(subject)
        .issuer_name(subject)
        .public_key(private.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=VALID_DAYS))
        .add_extension(x509.SubjectAlternativeName(alt), critical=False)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .sign(private, hashes.SHA256())
    )
    key_pem = private.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )
    try:
        cert.parent.mkdir(parents=True, exist_ok=True)
        _write_atomic(key, key_pem, 0o600)
        _write_atomic(cert, certificate.public_bytes(serialization.Encoding.PEM), 0o644)
    except OSError as exc:
        raise CertificateUnavailable(f"cannot write the certificate {cert}: {exc}") from None
    return True


def _subject_names(hosts: list[str]) -> list[str]:
    """The names a browser may reach the page by: the bind address, this host, loopback."""
    names = [h for h in hosts if h not in ("", "0.0.0.0", "::")]
    names += [socket.gethostname(), "localhost", "127.0.0.1"]
    return list(dict.fromkeys(names))


def _is_ip(name: str) -> bool:
    try:
        ipaddress.ip_address(name)
    except ValueError:
        return False
    return True


def _write_atomic(path: Path, data: bytes, mode: int) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, mode)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
