"""A role's watch of the run's orchestrator (agents/run_watch.py), on a real router: the token's
disappearance counts only once it stayed away for the grace, so a session that the router dropped
and that came back (a process starved of CPU for its lease) does not end the run's roles."""

from __future__ import annotations

import threading
import time

import zenoh

from agents.run_watch import OrchestratorWatch
from swarm.wire import keys

RUN = "t-watch"
GRACE_S = 0.5


def _watch(role: zenoh.Session) -> tuple[OrchestratorWatch, threading.Event]:
    called = threading.Event()
    return OrchestratorWatch(role, RUN, called.set, grace_s=GRACE_S), called


def _seen(watch: OrchestratorWatch, timeout: float = 30.0) -> bool:
    """Whether the watch saw the token within ``timeout`` (polled: the sample comes on a Zenoh thread)."""
    deadline = time.monotonic() + timeout
    while not watch.seen and time.monotonic() < deadline:
        time.sleep(0.01)
    return watch.seen


def test_a_token_gone_for_the_grace_is_the_orchestrator_gone(sessions) -> None:
    role, orchestrator = sessions
    watch, called = _watch(role)
    token = orchestrator.liveliness().declare_token(keys.orchestrator_alive(RUN))
    assert _seen(watch), "the watch never saw the orchestrator's token"
    token.undeclare()
    assert called.wait(30) and watch.gone.is_set()
    watch.close()


def test_a_token_back_within_the_grace_is_not_a_departure(sessions) -> None:
    role, orchestrator = sessions
    watch, called = _watch(role)
    alive = keys.orchestrator_alive(RUN)
    token = orchestrator.liveliness().declare_token(alive)
    assert _seen(watch), "the watch never saw the orchestrator's token"
    token.undeclare()
    token = orchestrator.liveliness().declare_token(alive)  # back at once (a reconnected session)
    assert not called.wait(4 * GRACE_S) and not watch.gone.is_set()
    token.undeclare()  # and now for good
    assert called.wait(30) and watch.gone.is_set()
    watch.close()
