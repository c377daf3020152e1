"""Zenoh session configuration shared by every process of a run.

Facts this follows (``shared/notes/zenoh-python.md``): multicast scouting is always off (runs on
one network would otherwise find each other), endpoints are explicit, and every process is a
client of the run's router unless told otherwise. ``ZENOH_CONFIG_OVERRIDE`` (Zenoh's own
convention, ``key=value;key=value`` with JSON5 values) is applied last, so containers and other
hosts can be pointed elsewhere by environment alone.

With a :class:`~swarm.security.credentials.Credential` the session authenticates with the run's per-run
credential (mutual TLS, user/password) and a router or peer enforces the run's access rules.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable

import zenoh

from swarm.security import credentials
from swarm.security.credentials import Credential

LEASE_ENV = "SWARM_LEASE_MS"
"""The environment variable with the lease every process of a run announces (ms), set by ``up``
for the processes it starts (:func:`orchestrator.conduct.swarm_run.lease_ms`)."""
DEFAULT_LEASE_MS = 1000
"""A hung process is declared dead after 1 s instead of Zenoh's default 10 s."""


def lease_from_env() -> int:
    """The lease of this process: ``$SWARM_LEASE_MS`` if set (a positive integer), else 1 s."""
    text = os.environ.get(LEASE_ENV, "").strip()
    if not text:
        return DEFAULT_LEASE_MS
    if not text.isdigit() or int(text) <= 0:
        raise ValueError(f"{LEASE_ENV}={text!r}: must be a positive number of milliseconds")
    return int(text)


def config(
    mode: str = "client",
    connect: Iterable[str] = (),
    listen: Iterable[str] = (),
    zid: str | None = None,
    gossip: bool | None = None,
    credential: Credential | None = None,
    lease_ms: int | None = None,
) -> zenoh.Config:
    """A Zenoh config for one process of a run (``gossip``: default on for routers and peers;
    ``lease_ms``: default :func:`lease_from_env`)."""
    cfg = zenoh.Config()
    cfg.insert_json5("mode", json.dumps(mode))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    if gossip is None:
        gossip = mode != "client"
    cfg.insert_json5("scouting/gossip/enabled", json.dumps(gossip))
    connect, listen = list(connect), list(listen)
    if connect:
        cfg.insert_json5("connect/endpoints", json.dumps(connect))
        # Wait for a router that is still starting rather than failing at once.
        cfg.insert_json5("connect/timeout_ms", "10000")
    if listen:
        cfg.insert_json5("listen/endpoints", json.dumps(listen))
    if mode == "router":
        cfg.insert_json5("routing/router/peers_failover_brokering", "true")
    # The low-latency transport (no batching; it needs QoS off) makes a lockstep step ~1.5x faster
    # here (measured with `python -m orchestrator bench`); it is negotiated per link, so a peer
    # without it still connects.
    cfg.insert_json5("transport/unicast/lowlatency", "true")
    cfg.insert_json5("transport/unicast/qos/enabled", "false")
    # No shared-memory transport: it brings no gain for these small messages (shared notes) and its
    # pool costs every process ~28 MB of RSS (router ~100 MB; measured with /proc, see docs/speed.md).
    cfg.insert_json5("transport/shared_memory/enabled", "false")
    cfg.insert_json5("transport/link/tx/lease", str(lease_ms or lease_from_env()))
    if zid:
        cfg.insert_json5("id", json.dumps(zid))
    if credential is not None:
        credential.apply(cfg, mode, [*connect, *listen])
    _apply_override(cfg, os.environ.get("ZENOH_CONFIG_OVERRIDE", ""))
    return cfg


def for_role(
    role: str,
    run: str,
    credentials_dir: str | None,
    mode: str = "client",
    connect: Iterable[str] = (),
    listen: Iterable[str] = (),
    gossip: bool | None = None,
    lease_ms: int | None = None,
) -> tuple[zenoh.Config, Credential | None]:
    """The config of the process of ``role`` in ``run``: its fixed session id and, given a
    credentials folder (or ``SWARM_CREDENTIALS``), its credential. Raises CredentialError."""
    cred = credentials.from_args(credentials_dir, role)
    cfg = config(
        mode,
        connect=connect,
        listen=listen,
        gossip=gossip,
        credential=cred,
        zid=credentials.session_zid(role, run, cred),
        lease_ms=lease_ms,
    )
    return cfg, cred


def _apply_override(cfg: zenoh.Config, override: str) -> None:
    """Apply ``key=value;key=value`` (JSON5 values), Zenoh's ZENOH_CONFIG_OVERRIDE convention."""
    for item in filter(None, (part.strip() for part in override.split(";"))):
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"ZENOH_CONFIG_OVERRIDE: {item!r} is not key=value")
        cfg.insert_json5(key.strip(), value.strip())
