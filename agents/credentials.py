"""A process's per-run credential: read from the run's credentials folder, applied to its Zenoh config.

The folder (made by ``orchestrator.run.credentials.generate``; ``up`` puts it in ``OUT/secrets``) holds
one certificate, key and password per role. A process names the folder (``--credentials DIR`` or
``SWARM_CREDENTIALS``) and knows its own role; :meth:`Credential.apply` then sets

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

import argparse
import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import zenoh

from swarm import files

ENV = "SWARM_CREDENTIALS"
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


def add_argument(p: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """The ``--credentials DIR`` option every process of a run has."""
    p.add_argument(
        "--credentials",
        default=None,
        metavar="DIR",
        help=f"the run's credentials folder (default ${ENV}); without it the session is "
        "unauthenticated, which only a run started with --insecure admits",
    )
