"""Wait until some Zenoh subscriber is interested in a key (a start-up barrier for containers).

    python wait_for_subscriber.py --connect tcp/router:7447 --key swarm/<run>/event/compose-probe

Exits 0 as soon as a publisher declared on ``--key`` matches at least one subscriber through the
router, 1 if none does within ``--timeout`` seconds (the router being down counts as none). The
entrypoint runs it with ``SWARM_WAIT_FOR=<key>`` before its command. (The agents of compose and
stack files wait in their own session instead, :mod:`agents.start_barrier`: this probe's session,
with the agent's credential, would be a second session of the agent's role, which the router
names as an impostor.) It costs one short
Zenoh session at start-up, unlike a compose healthcheck, which would ``docker exec`` every second
for the whole run.
"""

from __future__ import annotations

import argparse
import os
import sys
import time


def main(argv: list[str] | None = None) -> int:
    """Wait once; the exit code says whether a subscriber showed up."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--connect", action="append", default=[], help="Zenoh router endpoint")
    p.add_argument("--key", required=True, help="key expression that must have a subscriber")
    p.add_argument("--timeout", type=float, default=60.0, help="seconds to wait in all")
    args = p.parse_args(argv)

    import zenoh

    from agents import session as session_mod
    from agents.start_barrier import wait_for_subscriber

    # The entrypoint's SWARM_ROUTER (a router on another host) applies here too.
    connect = [os.environ["SWARM_ROUTER"]] if os.environ.get("SWARM_ROUTER") else args.connect
    if not connect:
        p.error("--connect (or SWARM_ROUTER) is required")
    deadline = time.monotonic() + args.timeout
    from swarm.security import credentials

    # With credentials (SWARM_CREDENTIALS: this container's role), a session of its own id.
    folder = os.environ.get(credentials.ENV)
    try:
        cred = credentials.Credential.load(folder, credentials.single_role(folder)) if folder else None
        cfg = session_mod.config("client", connect=connect, credential=cred)
    except credentials.CredentialError as exc:
        print(f"wait_for_subscriber: {exc}", file=sys.stderr)
        return 1
    cfg.insert_json5("connect/timeout_ms", str(max(1000, int(args.timeout * 1000))))
    try:
        with zenoh.open(cfg) as session:
            if not wait_for_subscriber(session, args.key, max(0.0, deadline - time.monotonic())):
                print(
                    f"wait_for_subscriber: nobody subscribed to {args.key} within {args.timeout:g} s",
                    file=sys.stderr,
                )
                return 1
    except zenoh.ZError as exc:
        print(f"wait_for_subscriber: cannot reach the router {connect}: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
