"""The realtime loop's scheduling priority: raised where permitted, reported either way."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from agents.clocks.priority import DEFAULT_RT_PRIORITY, auto_priority, raise_priority
from orchestrator.conduct.options import RunOptions
from orchestrator.conduct.swarm_run import SwarmRun
from swarm.scenario import load


def _in_child(level: int) -> tuple[str, str]:
    code = (
        f"import os; from agents.clocks.priority import raise_priority; r = raise_priority({level}); "
        "print(r); print(os.sched_getscheduler(0) == os.SCHED_FIFO)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split("\n")
    return out[0], out[1]


def test_no_priority_asked_leaves_the_thread_alone() -> None:
    assert raise_priority(0).startswith("normal priority (none asked for")
    assert os.sched_getscheduler(0) == os.SCHED_OTHER


@pytest.mark.skipif(os.geteuid() != 0, reason="SCHED_FIFO needs root (or CAP_SYS_NICE)")
def test_root_gets_sched_fifo_for_the_calling_thread() -> None:
    said, fifo = _in_child(10)
    assert said == "SCHED_FIFO priority 10" and fifo == "True"


@pytest.mark.skipif(os.geteuid() == 0, reason="root may always raise its priority")
def test_without_permission_it_says_so_instead_of_failing() -> None:
    said, fifo = _in_child(10)
    assert said in ("normal priority (not permitted to raise it)", "SCHED_FIFO priority 10") or said.startswith("nice")
    assert (fifo == "True") == said.startswith("SCHED_FIFO")


def test_fifo_only_when_the_loops_leave_a_core_to_spare() -> None:
    assert auto_priority(5, period_s=0.002, n_cores=2) == DEFAULT_RT_PRIORITY  # 1.5 ms of 2 ms: FIFO
    assert auto_priority(8, period_s=0.002, n_cores=2) == 0  # 2.4 ms of CPU every 2 ms: fills both
    assert auto_priority(8, period_s=0.002, n_cores=4) == DEFAULT_RT_PRIORITY
    assert auto_priority(1, period_s=1.0, n_cores=1) == 0  # one core: nothing to spare


def test_a_run_takes_the_users_priority_or_the_automatic_one(tmp_path) -> None:
    sc = load("scenarios/paper.toml")
    auto = SwarmRun(sc, RunOptions(out=tmp_path / "a"))
    assert auto.rt_priority == auto_priority(len(sc.agents), sc.h / sc.rtf)
    assert SwarmRun(sc, RunOptions(out=tmp_path / "b", rt_priority=0)).rt_priority == 0
    assert SwarmRun(sc, RunOptions(out=tmp_path / "c", rt_priority=30)).rt_priority == 30


@pytest.mark.skipif(os.geteuid() != 0, reason="SCHED_FIFO needs root (or CAP_SYS_NICE)")
def test_a_fifo_loop_that_falls_behind_competes_fairly_until_it_is_on_time() -> None:
    code = (
        "import os; from agents.clocks.priority import FairWhenBehind; p = FairWhenBehind(10); "
        "fifo = lambda: os.sched_getscheduler(0) == os.SCHED_FIFO; seen = [fifo()]; "
        "p.behind(0.5); seen.append(fifo()); p.behind(3); seen.append(fifo()); "
        "p.on_time(); seen.append(fifo()); print(seen, p.dropped)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "[True, True, False, True] 1"  # half a period behind: kept; 3: dropped; on time: back


def test_a_loop_without_fifo_is_left_alone_when_behind() -> None:
    code = (
        "import os; from agents.clocks.priority import FairWhenBehind; p = FairWhenBehind(0); "
        "p.behind(10); p.on_time(); print(os.sched_getscheduler(0) == os.SCHED_OTHER, p.dropped)"
    )
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip() == (
        "True 0"
    )
