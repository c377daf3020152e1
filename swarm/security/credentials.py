"""A run's credentials, in one home: issued for every role, read by a process, applied to its Zenoh config.

Issuing: ``generate(folder, run, n_agents)`` writes, with the folder mode 0700 and every file 0600:

- ``ca.pem``: the run's own certificate authority (its private key is never written: once the
  run's certificates are signed, nobody can make another one);
- ``<role>.pem`` + ``<role>.key``: an EC P-256 certificate (common name = the role, client and
  server use) and its key, for every role of :func:`swarm.security.acl.roles` and the ``router``;
- ``<role>.json``: the role's Zenoh user name and password (``transport/auth/usrpwd``);
- ``passwords``: the router's user/password dictionary (``user:password`` lines);
- ``access_control.json``: the run's Zenoh ``access_control`` section (:mod:`swarm.security.acl`);
- ``salt``: the random part of the run's fixed session ids (:func:`zid_of`).

Nothing here is home-made cryptography: the keys and certificates come from the ``cryptography``
package and are used by Zenoh's own TLS (rustls); passwords are 32 random bytes from ``secrets``.

Reading and applying (:class:`Credential`). The folder (made by :func:`generate`; ``up`` puts it in
``OUT/secrets``) holds one certificate, key and password per role. A process names the folder
(``--credentials DIR`` or ``SWARM_CREDENTIALS``) and knows its own role; :meth:`Credential.apply` then sets

- mutual TLS (``transport/link/tls``: the run's CA, the role's certificate and key on both the
  listening and the connecting side, ``enable_mtls``), so every endpoint must be ``tls/...``;
- user/password authentication (``transport/auth/usrpwd``): a client presents its role's user name
  and password, the router checks them against the run's dictionary;
- the run's ``access_control`` rules on the router, and in a mesh on every peer (each peer enforces
  them on its own ingress, and checks the passwords of those who dial it like a router; there the
  rules match the certificate's common name alone, since a peer learns no user name of the peers
  it dialled itself).

Missing or unreadable files are one-line errors naming the file.
"""

from __future__ import annotations

import datetime
import hashlib
import ipaddress
import json
import os
import secrets
import shutil
from dataclasses import dataclass
from pathlib import Path

import zenoh
from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from swarm import files
from swarm.security import CREDENTIALS_ENV, acl
from swarm.wire import keys

ENV = CREDENTIALS_ENV
ACL_FILE = "access_control.json"
DICTIONARY_FILE = "passwords"
SALT_FILE = "salt"


class CredentialError(ValueError):
    """A credential that cannot be used (the message names the file)."""


def _read(path: Path) -> str:
    try:
        return files.read_text(path, files.CREDENTIAL)
    except files.InputFileError as exc:
        raise CredentialError(str(exc)) from None


def zid_of(role: str, run: str, salt: str = "") -> str:
    """The fixed Zenoh session id of ``role`` in ``run`` (32 hex digits, no leading zero).

    Samples carry their publisher's session id in their source info, which receivers compare with
    this. The salt is the run's random secret when credentials are in use; without credentials
    (``--insecure``) the ids follow from the run id alone.
    """
    digest = hashlib.blake2b(f"{salt}/{run}/{role}".encode(), digest_size=16).hexdigest()
    return ("1" + digest[1:]) if digest[0] == "0" else digest


@dataclass(frozen=True)
class Credential:
    """One role's credential in one run's credentials folder."""

    folder: Path
    role: str

    @classmethod
    def load(cls, folder: str | Path, role: str) -> Credential:
        """Check that the role's files are there and readable (a one-line error names the first that is not)."""
        cred = cls(Path(folder), role)
        for name in ("ca.pem", f"{role}.pem", f"{role}.key", f"{role}.json", SALT_FILE):
            _read(cred.folder / name)
        return cred

    def file(self, name: str) -> Path:
        return self.folder / name

    def salt(self) -> str:
        return _read(self.file(SALT_FILE)).strip()

    def zid(self, role: str, run: str) -> str:
        return zid_of(role, run, self.salt())

    def _user(self) -> dict[str, str]:
        path = self.file(f"{self.role}.json")
        try:
            doc = json.loads(_read(path))
            return {"user": str(doc["user"]), "password": str(doc["password"])}
        except (ValueError, KeyError, TypeError):
            raise CredentialError(f"{path}: not a credential file (JSON with user and password)") from None

    def access_control(self, certificates_only: bool) -> dict[str, object]:
        """The run's rules; ``certificates_only`` for a peer, which learns the user name only of the
        peers that dialled it, not of those it dialled (their certificates it always has)."""
        path = self.file(ACL_FILE)
        try:
            doc = json.loads(_read(path))
        except ValueError:
            raise CredentialError(f"{path}: not JSON") from None
        if certificates_only:
            for subject in doc.get("subjects", []):
                subject.pop("usernames", None)
        return doc

    def apply(self, cfg: zenoh.Config, mode: str, endpoints: list[str]) -> None:
        """Set TLS, user/password authentication and (router, peer) the access rules on ``cfg``."""
        for ep in endpoints:
            if not ep.startswith("tls/"):
                raise CredentialError(
                    f"endpoint {ep}: with credentials ({self.folder}) every endpoint must be tls/HOST:PORT"
                )
        tls = {
            "root_ca_certificate": self.file("ca.pem"),
            "listen_certificate": self.file(f"{self.role}.pem"),
            "listen_private_key": self.file(f"{self.role}.key"),
            "connect_certificate": self.file(f"{self.role}.pem"),
            "connect_private_key": self.file(f"{self.role}.key"),
        }
        for key, path in tls.items():
            cfg.insert_json5(f"transport/link/tls/{key}", json.dumps(str(path)))
        cfg.insert_json5("transport/link/tls/enable_mtls", "true")
        # Identity is the certificate's chain to the run's CA and its common name, not a host name
        # (containers and other hosts reach the router under names no certificate could list).
        cfg.insert_json5("transport/link/tls/verify_name_on_connect", "false")
        # A client logs in; a router checks; a peer of a mesh does both (the peers of one ``up`` share
        # the run's folder, dictionary included).
        usrpwd: dict[str, str] = {} if mode == "router" else self._user()
        if mode != "client":
            _read(self.file(DICTIONARY_FILE))
            usrpwd["dictionary_file"] = str(self.file(DICTIONARY_FILE))
        cfg.insert_json5("transport/auth/usrpwd", json.dumps(usrpwd))
        if mode != "client":
            cfg.insert_json5("access_control", json.dumps(self.access_control(certificates_only=mode == "peer")))


def single_role(folder: str | Path) -> str:
    """The role of a one-role credentials folder (a container's): the certificate that is not the CA's."""
    roles = sorted(p.stem for p in Path(folder).glob("*.pem") if p.name != "ca.pem")
    if len(roles) != 1:
        raise CredentialError(f"{folder}: expected one role's credential, found {roles or 'none'}")
    return roles[0]


def session_zid(role: str, run: str, cred: Credential | None) -> str:
    """The fixed session id of ``role`` in ``run`` (salted by the run's credentials, if any)."""
    return zid_of(role, run, cred.salt() if cred else "")


def from_args(folder: str | None, role: str) -> Credential | None:
    """The credential named by ``--credentials`` (else ``SWARM_CREDENTIALS``), or None for none."""
    folder = folder or os.environ.get(ENV) or None
    return Credential.load(folder, role) if folder else None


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


def _ca_name(run: str) -> str:
    return f"swarm run {run} CA"


def run_of(folder: Path) -> str | None:
    """The run a credentials folder was made for (from its CA's name; None: not one of ours)."""
    data = files.read_bytes(folder / "ca.pem", files.CREDENTIAL)
    try:
        names = x509.load_pem_x509_certificate(data).subject.get_attributes_for_oid(NameOID.COMMON_NAME)
    except ValueError:
        raise files.InputFileError(f"{folder / 'ca.pem'}: not a PEM certificate") from None
    name = str(names[0].value) if names else ""
    head, tail = _ca_name("\0").split("\0")
    return name[len(head) : -len(tail)] if name.startswith(head) and name.endswith(tail) else None


def generate(folder: Path, run: str, n_agents: int) -> Path:
    """Make the credentials of one run in ``folder`` (created, or emptied of older credentials)."""
    keys.check_run_id(run)
    folder.mkdir(parents=True, exist_ok=True)
    os.chmod(folder, 0o700)
    ca_name = _ca_name(run)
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
