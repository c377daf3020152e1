"""An agent's start-up barrier: wait, in its own session, until some subscriber is interested in a key.

A container's agent may start before the run's recording subscribes; compose and stack set
``SWARM_AGENT_WAIT_FOR=<key>`` (a key only the recording's ``swarm/<run>/**`` matches) so that the
agent announces nothing before the recording holds it. The wait runs in the agent's own session,
under its role's session id: a separate probe process with the agent's credential would be a
second session of the role, which the router names as an impostor. ``docker/wait_for_subscriber.py``
(the entrypoint's ``SWARM_WAIT_FOR``, for other commands) waits the same way.
"""

from __future__ import annotations

import os
import time
from typing import Any

import zenoh

WAIT_ENV = "SWARM_AGENT_WAIT_FOR"
TIMEOUT_ENV = "SWARM_WAIT_TIMEOUT"
DEFAULT_TIMEOUT_S = 60.0


def wait_for_subscriber(session: zenoh.Session, key: str, timeout: float) -> bool:
    """Whether a publisher declared on ``key`` matched a subscriber within ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    publisher = session.declare_publisher(key)
    try:
        while not _matching(publisher):
            if time.monotonic() > deadline:
                return False
            time.sleep(0.02)
        return True
    finally:
        publisher.undeclare()


def _matching(publisher: zenoh.Publisher) -> bool:
    # zenoh's stub says matching_status is a bool; it is a MatchingStatus with a .matching bool
    status: Any = publisher.matching_status
    return bool(status.matching)


def timeout_s() -> float:
    """``$SWARM_WAIT_TIMEOUT`` in seconds (default 60); ValueError naming it when not a number."""
    text = os.environ.get(TIMEOUT_ENV, "").strip()
    try:
        return float(text) if text else DEFAULT_TIMEOUT_S
    except ValueError:
        raise ValueError(f"{TIMEOUT_ENV}={text!r}: not a number of seconds") from None


def asked() -> bool:
    """Whether ``$SWARM_AGENT_WAIT_FOR`` asks for the barrier (the session should then also wait
    that long for its router: a container's router may still be starting)."""
    return bool(os.environ.get(WAIT_ENV, "").strip())


def from_env(session: zenoh.Session) -> str | None:
    """Wait as ``$SWARM_AGENT_WAIT_FOR`` asks (``$SWARM_WAIT_TIMEOUT`` s, default 60); None when done
    or not asked, else the one-line reason it failed."""
    key = os.environ.get(WAIT_ENV, "").strip()
    if not key:
        return None
    try:
        timeout = timeout_s()
    except ValueError as exc:
        return str(exc)
    if wait_for_subscriber(session, key, timeout):
        return None
    return f"nobody subscribed to {key} within {timeout:g} s ({WAIT_ENV})"
