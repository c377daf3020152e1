"""Child processes of a run: start them, watch them, and never leave one behind.

Every child gets its own session (process group), so a Ctrl-C in the terminal reaches only the
orchestrator, which then stops the children in order. Output goes to ``<log_dir>/<name>.log``.
:meth:`Processes.terminate_all` sends SIGTERM, waits, then SIGKILLs what is left; it also runs
at interpreter exit.

When the orchestrator dies without cleaning up (SIGKILL, a crash), every child still ends itself
within ~2 s: each gets the read end of a pipe whose write end only this process holds, and the
parent-death signal when it is started from the main thread (:mod:`agents.parent_watch`).
SIGINT/SIGTERM are held back while a child is started and registered, so an interrupt during a
launch never leaves a child that nobody knows about.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from agents import parent_watch
from orchestrator.launch import procfs, signals

LAUNCH_WINDOW_PER_CORE = 8
"""Agents starting at once per core (launched, not yet ready): an agent's start (imports, plant,
TLS session) is ~0.5 s of CPU, and 101 started at once on 2 cores starved processes past the lease.
Measured on 2 loaded cores (`up --topology ring --agents 100`, the lease scaled): 101 agents ready
in 44 s all at once, in 181 s two per core (a small window loses the CPU to the machine's other
load); see docs/speed.md."""


@dataclass
class Child:
    name: str
    proc: subprocess.Popen[bytes]
    log: Path

    def tail(self, lines: int = 5) -> str:
        """The last lines of the child's output (for error messages)."""
        try:
            text = self.log.read_text(errors="replace").strip().splitlines()
        except OSError:
            return ""
        return " | ".join(text[-lines:])


class Processes:
    """The children of one run."""

    def __init__(self, log_dir: Path, env: dict[str, str] | None = None) -> None:
        self.log_dir = log_dir
        self.env = dict(env or {})  # given to every child (under the ``env`` of each start)
        self.children: dict[str, Child] = {}
        # The children's lifeline: they read the end-of-file of this pipe when this process is gone.
        self._lifeline_r, self._lifeline_w = os.pipe()
        atexit.register(self.terminate_all)

    def start(self, name: str, args: list[str], env: dict[str, str] | None = None) -> Child:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        log = self.log_dir / f"{name}.log"
        # The parent-death signal fires when the *thread* that started the child ends: only the
        # main thread lives as long as this process.
        pdeathsig = threading.current_thread() is threading.main_thread()
        lifeline = parent_watch.child_environment(self._lifeline_r, pdeathsig)
        with signals.deferred(), log.open("wb") as out:
            proc = subprocess.Popen(
                [sys.executable, *args],
                stdin=subprocess.DEVNULL,
                stdout=out,
                stderr=subprocess.STDOUT,
                start_new_session=True,
                pass_fds=(self._lifeline_r,),
                env={**os.environ, **self.env, **(env or {}), **lifeline, "PYTHONUNBUFFERED": "1"},
            )
            child = Child(name, proc, log)
            self.children[name] = child
        return child

    def exited(self) -> list[Child]:
        """Children that have exited (in any way) so far."""
        return [c for c in self.children.values() if c.proc.poll() is not None]

    def wait(self, names: list[str], timeout: float) -> bool:
        """Wait until the named children have exited; False on time-out."""
        deadline = time.monotonic() + timeout
        for name in names:
            child = self.children.get(name)
            if child is None:
                continue
            try:
                child.proc.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                return False
        return True

    def signal(self, name: str, sig: int) -> None:
        child = self.children.get(name)
        if child is not None and child.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(child.proc.pid, sig)

    def kill(self, name: str, timeout: float = 5.0) -> None:
        """SIGKILL one child (its process group) and wait for it."""
        self.signal(name, signal.SIGKILL)
        self.wait([name], timeout)

    def terminate(self, names: list[str], grace: float = 2.0) -> None:
        """SIGTERM the named children, SIGKILL those still alive after ``grace`` seconds."""
        for name in names:
            self.signal(name, signal.SIGTERM)
        if not self.wait(names, grace):
            for name in names:
                self.signal(name, signal.SIGKILL)
            self.wait(names, 2.0)

    def terminate_all(self, grace: float = 2.0) -> None:
        self.terminate(list(self.children), grace)

    def close(self, grace: float = 2.0) -> None:
        """Terminate what still runs and release the lifeline pipe (for a long-lived process that
        starts many runs, e.g. a sweep's worker); the object is not used after this."""
        self.terminate_all(grace)
        atexit.unregister(self.terminate_all)
        for fd in (self._lifeline_r, self._lifeline_w):
            with contextlib.suppress(OSError):
                os.close(fd)

    def cpu_seconds(self) -> dict[str, float]:
        """CPU time (user + system, every thread) used so far by each running child (``/proc``)."""
        out = {}
        for name, child in self.children.items():
            cpu = procfs.cpu_seconds(child.proc.pid)
            if cpu is not None:
                out[name] = cpu
        return out
