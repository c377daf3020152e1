"""The roles of a run end when the run's orchestrator is gone.

``up`` holds the liveliness token ``swarm/<run>/alive/orchestrator`` for the whole run. A role
that is not a child of the orchestrator (a container of a compose swarm, an agent on another
host) cannot rely on its parent process, so it watches that token: once it has seen the token,
its disappearance (the orchestrator exited, was killed, or its host went away: Zenoh's lease)
calls ``on_gone`` once. A role started before the orchestrator simply waits for it, as before.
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
    """Calls ``on_gone()`` (on a Zenoh thread) when the orchestrator's token disappears."""

    def __init__(self, session: zenoh.Session, run: str, on_gone: Callable[[], None]) -> None:
        self.seen = False
        self.gone = threading.Event()
        self._on_gone = on_gone
        self._sub = session.liveliness().declare_subscriber(keys.orchestrator_alive(run), self._on_sample, history=True)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            self.seen = True
        elif self.seen and not self.gone.is_set():
            self.gone.set()
            self._on_gone()

    def close(self) -> None:
        self._sub.undeclare()


def terminate_self(who: str, unless: threading.Event | None = None) -> Callable[[], None]:
    """An ``on_gone`` that asks this process for its clean stop (SIGTERM to itself), unless the
    process is stopping already (``unless`` is set: e.g. the orchestrator sent Stop, then left)."""

    def gone() -> None:
        if unless is not None and unless.is_set():
            return
        print(f"{who}: the run's orchestrator is gone: ending", file=sys.stderr, flush=True)
        os.kill(os.getpid(), signal.SIGTERM)

    return gone
