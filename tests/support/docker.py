"""Helpers of the container tests: the ``docker`` command line, and progress lines on stderr."""

from __future__ import annotations

import fcntl
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

IMAGE = os.environ.get("SWARM_DOCKER_IMAGE", "swarm")
"""The tag of the image the container tests build and run (``SWARM_DOCKER_IMAGE``, default ``swarm``)."""


def docker(args: list[str], timeout: float, **kw: Any) -> subprocess.CompletedProcess[str]:
    """``docker ARGS`` to completion, its output captured as text."""
    return subprocess.run(["docker", *args], capture_output=True, text=True, timeout=timeout, **kw)


def say(text: str) -> None:
    """A line on the test's stderr at once (``pytest -s`` shows it): timings of the container tests."""
    print(f"[docker] {text}", file=sys.stderr, flush=True)


ENGINE_LOCK = Path(tempfile.gettempdir()) / "swarm-tests-docker-engine.lock"
"""The machine-wide lock that gives one test session at a time the Docker engine (see :func:`engine_turn`)."""


@contextmanager
def engine_turn(what: str) -> Iterator[None]:
    """Hold the Docker engine for ``what`` against every other test session on this machine.

    One engine is shared by every suite that runs here: two suites side by side would each
    ``docker swarm init`` and ``leave`` under the other's stacks and retag the image mid-run. The
    container modules take their turn with an exclusive ``flock`` on :data:`ENGINE_LOCK`; the kernel
    releases it when the holder ends, however it ends, so a killed session never leaves it held."""
    with ENGINE_LOCK.open("a") as lock:
        t0 = time.monotonic()
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            say(f"{what}: waiting for another test session's turn on the Docker engine")
            fcntl.flock(lock, fcntl.LOCK_EX)
            say(f"{what}: the engine is ours after {time.monotonic() - t0:.0f} s")
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
