"""Fixtures of the end-to-end tests: swarms run in the background, and the swarm image, built once per
test session."""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from tests.support import kill_run, up_background
from tests.support.docker import IMAGE, docker, engine_turn, say

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def swarm_in_background() -> Iterator[Callable[..., subprocess.Popen[str]]]:
    """``swarm_in_background(*up_args)`` starts ``up`` in the background (its ``--run`` named) and
    gives its process; at the end of the test each one still running is killed, and every process of
    its run with it (:func:`tests.support.kill_run`)."""
    started: list[tuple[subprocess.Popen[str], str]] = []

    def start(*args: str) -> subprocess.Popen[str]:
        proc = up_background(*args)
        started.append((proc, args[args.index("--run") + 1]))
        return proc

    yield start
    for proc, run in started:
        if proc.poll() is None:
            proc.kill()
        kill_run(run)


@pytest.fixture(scope="session")
def docker_image() -> str:
    """The swarm image, built from this checkout once per session, for the compose and the stack
    tests alike (cached layers make a rebuild quick): the offline path
    (``docker/build-offline-base.sh``) when ``python:3.11-slim`` is not on the machine, so no
    registry is ever asked. ``SWARM_DOCKER_BASE`` forces a base image, ``SWARM_DOCKER_IMAGE`` the tag.
    Skips (with the reason) where there is no Docker engine."""
    if shutil.which("docker") is None:
        pytest.skip("no docker command on this machine")
    info = docker(["info", "--format", "{{.ServerVersion}}"], 60)
    if info.returncode != 0:
        pytest.skip(f"no Docker engine reachable: {info.stderr.strip()[:300]}")
    with engine_turn("image build"):  # the base and the tag are the machine's, not this session's
        base = os.environ.get("SWARM_DOCKER_BASE")
        if base is None and docker(["image", "inspect", "python:3.11-slim"], 60).returncode == 0:
            base = "python:3.11-slim"
        build = ["build", "-f", "docker/Dockerfile", "-t", IMAGE]
        t0 = time.monotonic()
        if base is None:
            # No registry is asked: the offline base (debootstrap + wheels), cached between runs.
            if os.geteuid() != 0:
                pytest.skip("python:3.11-slim is not on this machine and the offline base needs root (debootstrap)")
            script = str(REPO / "docker" / "build-offline-base.sh")
            offline = subprocess.run([script], capture_output=True, text=True, timeout=1200, cwd=REPO)
            if offline.returncode != 0:
                pytest.skip(f"cannot build the offline base image: {offline.stderr.strip()[-600:]}")
            say(f"offline base ready in {time.monotonic() - t0:.0f} s")
            build += ["--build-arg", "BASE=swarm-base:offline", "--build-arg", "WHEELS=docker/_offline/wheels"]
        elif base != "python:3.11-slim":
            build += ["--build-arg", f"BASE={base}"]
        t1 = time.monotonic()
        built = docker([*build, "."], 1500, cwd=REPO)
        assert built.returncode == 0, f"docker build failed:\n{built.stdout[-3000:]}\n{built.stderr[-3000:]}"
        say(f"image {IMAGE} built in {time.monotonic() - t1:.0f} s (base {base or 'swarm-base:offline'})")
        probe = "import zenoh, fmpy, plant_fmu, orchestrator, agents; from plant_fmu import resolve_fmu; "
        smoke = docker(["run", "--rm", IMAGE, "python", "-c", probe + "print(resolve_fmu('builtin:wmr'))"], 120)
        assert smoke.returncode == 0, smoke.stderr
    return IMAGE
