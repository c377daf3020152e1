"""A child that does not start is named with the reason (issue 16: "router did not start: " said nothing)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from orchestrator.conduct.conductor import RunFault
from orchestrator.conduct.swarm_run import _wait_for_line
from orchestrator.launch.processes import Child


def _child(tmp_path: Path, code: str) -> Child:
    log = tmp_path / "router.log"
    with log.open("wb") as out:
        proc = subprocess.Popen([sys.executable, "-c", code], stdout=out, stderr=subprocess.STDOUT)
    proc.wait(timeout=60)
    return Child("router", proc, log)


def test_a_router_killed_during_start_up_is_named_with_the_signal(tmp_path: Path) -> None:
    child = _child(tmp_path, "import os, signal; os.kill(os.getpid(), signal.SIGKILL)")
    with pytest.raises(RunFault) as err:
        _wait_for_line(child, "ready", 60.0)
    assert str(err.value) == "router did not start: it was killed by SIGKILL, before writing to its log"


def test_a_router_that_exits_during_start_up_is_named_with_its_code_and_last_line(tmp_path: Path) -> None:
    child = _child(tmp_path, "import sys; print('router: address in use', flush=True); sys.exit(2)")
    with pytest.raises(RunFault) as err:
        _wait_for_line(child, "ready", 60.0)
    assert str(err.value) == "router did not start: it exited with code 2; its log: router: address in use"
