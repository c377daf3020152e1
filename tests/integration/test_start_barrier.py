"""An agent's start-up barrier (agents/start_barrier.py) on a real router: it passes once a
subscriber matches the key, and says in one line why not when none does within the timeout."""

from __future__ import annotations

from agents import start_barrier

KEY = "swarm/t-barrier/event/compose-probe"


def test_the_barrier_passes_once_the_recording_subscribes(sessions, monkeypatch) -> None:
    agent, recording = sessions
    subscriber = recording.declare_subscriber("swarm/t-barrier/**", lambda _sample: None)
    monkeypatch.setenv(start_barrier.WAIT_ENV, KEY)
    assert start_barrier.asked()
    assert start_barrier.from_env(agent) is None
    subscriber.undeclare()


def test_without_a_subscriber_the_barrier_names_the_key_and_the_wait(sessions, monkeypatch) -> None:
    agent, _recording = sessions
    monkeypatch.setenv(start_barrier.WAIT_ENV, KEY)
    monkeypatch.setenv(start_barrier.TIMEOUT_ENV, "0.3")
    assert start_barrier.from_env(agent) == f"nobody subscribed to {KEY} within 0.3 s (SWARM_AGENT_WAIT_FOR)"
    monkeypatch.setenv(start_barrier.TIMEOUT_ENV, "soon")
    assert start_barrier.from_env(agent) == "SWARM_WAIT_TIMEOUT='soon': not a number of seconds"


def test_not_asked_the_barrier_does_not_wait(sessions, monkeypatch) -> None:
    agent, _recording = sessions
    monkeypatch.delenv(start_barrier.WAIT_ENV, raising=False)
    assert not start_barrier.asked() and start_barrier.from_env(agent) is None
