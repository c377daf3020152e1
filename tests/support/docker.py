"""Helpers of the container tests: the ``docker`` command line, and progress lines on stderr."""

from __future__ import annotations

import os
import subprocess
import sys
from typing import Any

IMAGE = os.environ.get("SWARM_DOCKER_IMAGE", "swarm")
"""The tag of the image the container tests build and run (``SWARM_DOCKER_IMAGE``, default ``swarm``)."""


def docker(args: list[str], timeout: float, **kw: Any) -> subprocess.CompletedProcess[str]:
    """``docker ARGS`` to completion, its output captured as text."""
    return subprocess.run(["docker", *args], capture_output=True, text=True, timeout=timeout, **kw)


def say(text: str) -> None:
    """A line on the test's stderr at once (``pytest -s`` shows it): timings of the container tests."""
    print(f"[docker] {text}", file=sys.stderr, flush=True)
