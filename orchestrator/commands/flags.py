"""Flags that several commands share: the run's security (``up``, ``compose``) and reaching a running
swarm (``impair``, ``fault``)."""

from __future__ import annotations

import argparse

from orchestrator.conduct.request import RunTarget
from swarm.command_line import add_credentials_flag
from swarm.security import credentials


def add_target(p: argparse.ArgumentParser) -> None:
    """``--run``, ``--connect`` and ``--credentials``: where the run is and the right to ask it."""
    p.add_argument("--run", required=True, help="the run id (printed by up)")
    p.add_argument("--connect", required=True, help="the run's Zenoh router, e.g. tls/127.0.0.1:22291 (printed by up)")
    add_credentials_flag(p)


def target(args: argparse.Namespace) -> RunTarget:
    return RunTarget(args.run, args.connect, args.credentials)


def security_flags(p: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """``--insecure`` and ``--credentials DIR``: the run's security choice."""
    p.add_argument(
        "--insecure",
        action="store_true",
        help="no credentials, no TLS, no access control: anyone who reaches the network may join, "
        "publish and command (for experiments only)",
    )
    p.add_argument(
        "--credentials",
        default=None,
        metavar="DIR",
        help="use this credentials folder (made by `python -m orchestrator credentials` or `compose`; "
        f"default ${credentials.ENV}) instead of fresh ones in OUT/secrets; needed with "
        "--connect or --join",
    )
