"""A child process of a run ends itself when its parent is gone, however the parent went.

The orchestrator (:mod:`orchestrator.launch.processes`) starts every child with three environment
variables; the child's entry point calls :func:`arm_from_environment` first thing:

- ``SWARM_PARENT_PID``: the parent's pid. If the parent is already gone when the child arms
  (it died while the child was starting), the child ends at once.
- ``SWARM_PARENT_FD``: the read end of a pipe whose write end only the parent holds. When the
  parent dies, for any reason (SIGKILL included), the kernel closes it and the read returns
  end-of-file: a watch thread then asks the process to stop (SIGTERM, the role's own clean stop:
  the recorder finalizes its file, an agent closes its session) and, should it still run
  ``GRACE_S`` later (a main thread blocked in a receive does not see signals), ends it with
  ``os._exit(ORPHAN_EXIT)``. Without the pipe the thread polls ``os.getppid()`` instead.
- ``SWARM_PDEATHSIG=1``: also ask Linux for SIGTERM on the parent's death
  (``prctl(PR_SET_PDEATHSIG)``): instant, but it fires when the parent *thread* that started the
  child ends, so the launcher sets it only when it starts children from its main thread (which
  lives as long as the process). Elsewhere the pipe alone does the job.

The variables are removed from the environment once read, so the child's own children do not
inherit a parent that is not theirs.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time

from swarm.exit_codes import ExitCode

ENV_PID = "SWARM_PARENT_PID"
ENV_FD = "SWARM_PARENT_FD"
ENV_PDEATHSIG = "SWARM_PDEATHSIG"
GRACE_S = 1.9
"""Seconds a child has for its clean stop after its parent is gone, before it is ended."""
ORPHAN_EXIT = ExitCode.TERMINATED
"""Exit code of a child ended by the watch (as if terminated by SIGTERM)."""
POLL_S = 0.2
_PR_SET_PDEATHSIG = 1


def _set_pdeathsig(sig: int) -> bool:
    """Ask the kernel to send ``sig`` when the parent (thread) dies; False where unsupported."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _orphaned(parent: int, signalled: bool) -> None:
    print(f"parent process {parent} is gone: ending", file=sys.stderr, flush=True)
    if not signalled:  # the kernel's SIGTERM already asked for the clean stop otherwise
        os.kill(os.getpid(), signal.SIGTERM)
    time.sleep(GRACE_S)
    os._exit(ORPHAN_EXIT)


def _watch(parent: int, fd: int | None, signalled: bool) -> None:
    if fd is not None:
        while True:
            try:
                if not os.read(fd, 64):
                    break  # end of file: every write end is closed, the parent is gone
            except InterruptedError:
                continue
            except OSError:
                break
    else:
        while os.getppid() == parent:
            time.sleep(POLL_S)
    _orphaned(parent, signalled)


def arm(parent: int, fd: int | None = None, pdeathsig: bool = False) -> None:
    """End this process when ``parent`` is gone (see the module docstring)."""
    signalled = pdeathsig and _set_pdeathsig(signal.SIGTERM)
    if os.getppid() != parent:  # it died before we could arm: nobody will signal us
        signalled = False
    threading.Thread(target=_watch, args=(parent, fd, signalled), name="parent-watch", daemon=True).start()


def arm_from_environment() -> bool:
    """:func:`arm` from the variables the launcher set; False (and nothing done) without them."""
    pid = os.environ.pop(ENV_PID, "")
    fd = os.environ.pop(ENV_FD, "")
    pdeathsig = os.environ.pop(ENV_PDEATHSIG, "") == "1"
    if not pid.isdigit():
        return False
    arm(int(pid), int(fd) if fd.isdigit() else None, pdeathsig)
    return True


def child_environment(read_fd: int | None, pdeathsig: bool) -> dict[str, str]:
    """The variables a launcher gives a child so that it ends with the launcher."""
    env = {ENV_PID: str(os.getpid()), ENV_PDEATHSIG: "1" if pdeathsig else "0"}
    if read_fd is not None:
        env[ENV_FD] = str(read_fd)
    return env
