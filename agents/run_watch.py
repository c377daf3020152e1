"""The roles of a run end when the run's orchestrator is gone.

``up`` holds the liveliness token ``swarm/<run>/alive/orchestrator`` for the whole run. A role
that is not a child of the orchestrator (a container of a compose swarm, an agent on another
host) cannot rely on its parent process, so it watches that token: once it has seen the token,
its disappearance (the orchestrator exited, was killed, or its host went away: Zenoh's lease)
calls ``on_gone`` once. A role started before the orchestrator simply waits for it, as before.

A token that is back within ``grace_s`` was not a departure: a process starved of CPU for its lease
on a loaded machine is dropped by the router, and its session reconnects and declares its token
again (seen: a realtime run's leader ended itself at t = 0.78 s, "the run's orchestrator is gone",
with the orchestrator alive). The default grace is twice the run's lease plus one second.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Callable

import zenoh

from swarm.wire import keys

OUTLIVE_ENV = "SWARM_OUTLIVE_ORCHESTRATOR"
"""Seconds an agent that finished waits for the run's orchestrator to leave before it exits (0, the
default: it exits at once). The compose file sets it: ``--exit-code-from orchestrator`` stops every
container, and stops showing their logs, once the first one exits, so the orchestrator must be the
first, after its table is printed."""


def outlive_s() -> float:
    """``$SWARM_OUTLIVE_ORCHESTRATOR`` as seconds (unset, empty or not a number >= 0: 0)."""
    try:
        return max(0.0, float(os.environ.get(OUTLIVE_ENV) or 0))
    except ValueError:
        return 0.0


class OrchestratorWatch:
    """Calls ``on_gone()`` (on a timer thread) once the orchestrator's token has been gone for
    ``grace_s`` seconds (default :func:`default_grace_s`)."""

    def __init__(
        self, session: zenoh.Session, run: str, on_gone: Callable[[], None], grace_s: float | None = None
    ) -> None:
        self.seen = False
        self.gone = threading.Event()
        self._on_gone = on_gone
        self._grace_s = default_grace_s() if grace_s is None else grace_s
        self._lock = threading.Lock()
        self._present = False
        self._timer: threading.Timer | None = None
        self._sub = session.liveliness().declare_subscriber(keys.orchestrator_alive(run), self._on_sample, history=True)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        with self._lock:
            self._present = sample.kind == zenoh.SampleKind.PUT
            if self._present:
                self.seen = True
            elif self.seen and not self.gone.is_set() and self._timer is None:
                self._timer = threading.Timer(self._grace_s, self._expire)
                self._timer.daemon = True
                self._timer.start()

    def _expire(self) -> None:
        with self._lock:
            self._timer = None
            if self._present or self.gone.is_set():
                return  # back within the grace
            self.gone.set()
        self._on_gone()

    def close(self) -> None:
        self._sub.undeclare()
        with self._lock:
            if self._timer is not None:
                self._timer.cancel()
                self._timer = None


def default_grace_s() -> float:
    """Twice this process's lease (``$SWARM_LEASE_MS``, :func:`agents.session.lease_from_env`) plus 1 s."""
    from agents.session import lease_from_env  # its credentials' imports are not needed otherwise

    try:
        lease_ms = lease_from_env()
    except ValueError:
        lease_ms = 1000
    return 2 * lease_ms / 1000 + 1.0


def terminate_self(who: str, unless: threading.Event | None = None) -> Callable[[], None]:
    """An ``on_gone`` that asks this process for its clean stop (SIGTERM to itself), unless the
    process is stopping already (``unless`` is set: e.g. the orchestrator sent Stop, then left)."""

    def gone() -> None:
        if unless is not None and unless.is_set():
            return
        print(f"{who}: the run's orchestrator is gone: ending", file=sys.stderr, flush=True)
        os.kill(os.getpid(), signal.SIGTERM)

    return gone
