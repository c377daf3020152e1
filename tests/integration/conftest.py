"""Fixtures of the integration tests (real processes and Zenoh sessions, no swarm)."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import pytest
import zenoh

from agents import session as session_mod
from orchestrator.launch.router import free_port


@pytest.fixture
def sessions() -> Iterator[list[zenoh.Session]]:
    """A Zenoh router on a free loopback port and two client sessions of it (no credentials),
    closed at the end of the test."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with contextlib.ExitStack() as stack:
        stack.enter_context(zenoh.open(session_mod.config("router", listen=[endpoint])))
        yield [stack.enter_context(zenoh.open(session_mod.config("client", connect=[endpoint]))) for _ in range(2)]
