"""A run's security choice, as ``up`` makes it, and ``python -m orchestrator credentials``.

By default ``up`` makes fresh credentials in ``OUT/secrets`` (:mod:`swarm.security.credentials`):
every process authenticates with its role's certificate (mutual TLS) and, as a client of the
router, its password; the router enforces the run's access rules. ``--insecure`` turns all of it
off (plain TCP, anyone who reaches the network can join) and says so in the output, ``metrics.json``
and the recording's metadata. With ``--connect``/``--join`` the processes already running were given
credentials from a folder made beforehand (``python -m orchestrator credentials``, or ``compose``);
``up --credentials DIR`` uses that folder.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from swarm.security import credentials

SECURE = "mutual TLS + user/password + access control (default deny)"
MESH = "mutual TLS + user/password + access control on every peer's ingress (a mesh, no router)"
INSECURE = "INSECURE: no authentication, no access control (--insecure)"


@dataclass(frozen=True)
class SecurityChoice:
    """What the user chose: ``insecure`` (no credentials at all), or a ``credentials`` folder made
    beforehand (default ``$SWARM_CREDENTIALS``), or neither: fresh credentials for the run."""

    insecure: bool = False
    credentials: str | Path | None = None


@dataclass(frozen=True)
class RunSecurity:
    folder: Path | None  # None: insecure
    mesh: bool = False

    @property
    def scheme(self) -> str:
        """The endpoint scheme of the run's links."""
        return "tls" if self.folder else "tcp"

    def flags(self) -> list[str]:
        """The command-line flags that give a child process its credentials."""
        return ["--credentials", str(self.folder)] if self.folder else []

    def describe(self) -> str:
        if self.folder is None:
            return INSECURE
        return MESH if self.mesh else SECURE

    def metadata(self) -> str:
        return "insecure" if self.folder is None else ("mtls+usrpwd+acl-mesh" if self.mesh else "mtls+usrpwd+acl")


def given_folder(choice: SecurityChoice, run: str, *, external: bool) -> Path | None:
    """The credentials folder given for ``run`` (None: none given), once it is known to be a readable
    credential of that very run; checked before anything is written or started. ``external``: the
    processes are already running (``--connect``/``--join``), so a folder must be given."""
    given = choice.credentials or os.environ.get(credentials.ENV)
    if choice.insecure:
        if choice.credentials:
            raise ValueError("--insecure and --credentials contradict each other: give one of them")
        return None
    if not given:
        if external:
            raise ValueError(
                "--connect/--join: the processes already running hold a run's credentials; give the "
                "same folder with --credentials DIR (or run everything with --insecure)"
            )
        return None
    folder = Path(given)
    credentials.Credential.load(folder, "orchestrator")  # a one-line error if it is not one
    made_for = credentials.run_of(folder)
    if made_for != run:
        flag = "--credentials" if choice.credentials else f"${credentials.ENV}"
        whose = f"the credentials of run {made_for}" if made_for else "not the credentials of a swarm run"
        hint = f"give --run {made_for} or" if made_for else "give"
        raise ValueError(f"{flag} {folder}: {whose}, not of run {run}; {hint} the folder made for this run")
    return folder


def prepare(choice: SecurityChoice, run: str, out: Path, n_agents: int, *, mesh: bool, external: bool) -> RunSecurity:
    """The run's security; fresh credentials in ``out/secrets`` unless told otherwise.

    ``mesh``: the run is a mesh of peers (no router); ``external``: see :func:`given_folder`.
    """
    folder = given_folder(choice, run, external=external)
    if folder is None and not choice.insecure:
        folder = credentials.generate(out / "secrets", run, n_agents)
    return RunSecurity(folder, mesh)
