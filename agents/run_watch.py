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
