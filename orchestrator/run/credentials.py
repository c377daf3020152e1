"""Per-run credentials: a fresh CA, a certificate and a password per role, and the router's rules.

``generate(folder, run, n_agents)`` writes, with the folder mode 0700 and every file 0600:

- ``ca.pem``: the run's own certificate authority (its private key is never written: once the
  run's certificates are signed, nobody can make another one);
- ``<role>.pem`` + ``<role>.key``: an EC P-256 certificate (common name = the role, client and
  server use) and its key, for every role of :func:`swarm.acl.roles` and the ``router``;
- ``<role>.json``: the role's Zenoh user name and password (``transport/auth/usrpwd``);
- ``passwords``: the router's user/password dictionary (``user:password`` lines);
- ``access_control.json``: the run's Zenoh ``access_control`` section (:mod:`swarm.acl`);
- ``salt``: the random part of the run's fixed session ids (:func:`agents.credentials.zid_of`).

Nothing here is home-made cryptography: the keys and certificates come from the ``cryptography``
package and are used by Zenoh's own TLS (rustls); passwords are 32 random bytes from ``secrets``.
"""

from __future__ import annotations

import datetime
import ipaddress
import json
import os
import secrets
import shutil
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from agents.credentials import ACL_FILE, DICTIONARY_FILE, SALT_FILE
from swarm import acl, keys

VALID_FOR = datetime.timedelta(days=30)


def _write(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` created with mode 0600 (never readable by others, not even briefly)."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as out:
        out.write(data)
    os.chmod(path, 0o600)


def _name(common_name: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common_name)])


def _certificate(
    subject: str, key: ec.EllipticCurvePrivateKey, ca_key: ec.EllipticCurvePrivateKey, issuer: str, is_ca: bool
) -> x509.Certificate:
    now = datetime.datetime.now(datetime.UTC)
    builder = (
        x509.CertificateBuilder()
        .subject_name(_name(subject))
        .issuer_name(_name(issuer))
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + VALID_FOR)
        .add_extension(x509.BasicConstraints(ca=is_ca, path_length=0 if is_ca else None), critical=True)
        .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False)
    )
    if is_ca:
        builder = builder.add_extension(
            x509.KeyUsage(
                digital_signature=True,
                key_cert_sign=True,
                crl_sign=True,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        ).add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
    else:
        # Zenoh checks the certificate chain and, for a server, not the host name (the connecting
        # side sets verify_name_on_connect=false): the identity is the common name under this CA.
        builder = builder.add_extension(
            x509.SubjectAlternativeName(
                [x509.DNSName(subject), x509.DNSName("localhost"), x509.IPAddress(ipaddress.ip_address("127.0.0.1"))]
            ),
            critical=False,
        ).add_extension(
            x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]), critical=False
        )
    return builder.sign(ca_key, hashes.SHA256())


def _pem_key(key: ec.EllipticCurvePrivateKey) -> bytes:
    return key.private_bytes(
        serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()
    )


def generate(folder: Path, run: str, n_agents: int) -> Path:
    """Make the credentials of one run in ``folder`` (created, or emptied of older credentials)."""
    keys.check_run_id(run)
    folder.mkdir(parents=True, exist_ok=True)
    os.chmod(folder, 0o700)
    ca_name = f"swarm run {run} CA"
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca = _certificate(ca_name, ca_key, ca_key, ca_name, is_ca=True)
    _write(folder / "ca.pem", ca.public_bytes(serialization.Encoding.PEM))
    dictionary = []
    for role in [acl.ROUTER, *acl.roles(n_agents)]:
        key = ec.generate_private_key(ec.SECP256R1())
        _write(
            folder / f"{role}.pem",
            _certificate(role, key, ca_key, ca_name, is_ca=False).public_bytes(serialization.Encoding.PEM),
        )
        _write(folder / f"{role}.key", _pem_key(key))
        password = secrets.token_urlsafe(32)
        _write(folder / f"{role}.json", json.dumps({"user": role, "password": password}).encode())
        if role != acl.ROUTER:
            dictionary.append(f"{role}:{password}\n")
    _write(folder / DICTIONARY_FILE, "".join(dictionary).encode())
    _write(folder / ACL_FILE, json.dumps(acl.access_control(run, n_agents), indent=1).encode())
    _write(folder / SALT_FILE, secrets.token_hex(16).encode())
    return folder


def files_of(role: str) -> list[str]:
    """The files of a credentials folder that the process of ``role`` needs (and nothing more)."""
    own = ["ca.pem", f"{role}.pem", f"{role}.key", f"{role}.json", SALT_FILE]
    return [*own, DICTIONARY_FILE, ACL_FILE] if role == acl.ROUTER else own


def export_role(folder: Path, role: str, dest: Path) -> Path:
    """Copy ``role``'s files of ``folder`` to the folder ``dest`` (0700, files 0600): one container's
    credential, which holds no other role's key or password."""
    dest.mkdir(parents=True, exist_ok=True)
    os.chmod(dest, 0o700)
    for name in files_of(role):
        _write(dest / name, (folder / name).read_bytes())
    return dest


def generate_per_role(folder: Path, run: str, n_agents: int) -> dict[str, Path]:
    """A run's credentials split into one folder per role (``folder/<role>/``), e.g. for containers."""
    whole = generate(folder / ".all", run, n_agents)
    try:
        return {role: export_role(whole, role, folder / role) for role in [acl.ROUTER, *acl.roles(n_agents)]}
    finally:
        shutil.rmtree(whole)
