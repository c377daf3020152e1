"""Resource guards: a launch this machine cannot hold is refused before anything starts."""

from __future__ import annotations

import os
import resource
import subprocess
import sys
from pathlib import Path

import pytest

from orchestrator.launch import guards
from tests.support import REPO, kill_run, processes_of, up

ROOMY = guards.Machine(
    mem_available=64 * 1024**3, nofile_soft=1024, nofile_hard=1 << 20, threads=1 << 20, ephemeral_ports=28000
)


def _launch(n: int, mesh: bool = False) -> guards.Launch:
    return guards.Launch(agents=n, run_agents=n, router=not mesh, recorder=True, view=False, mesh=mesh)


def test_a_thousand_agents_are_refused_before_anything_starts(tmp_path: Path) -> None:
    out = tmp_path / "big"
    res = up("--topology", "ring", "--agents", "1000", "--run", "t-big", "--out", str(out), timeout=120)
    assert res.returncode == 2, res.stdout + res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "memory" in lines[0] and "MemAvailable" in lines[0] and "--force" in lines[0], lines
    assert not out.exists() and not processes_of("t-big")


def _up_with_fd_limit(limit: int, *args: str) -> subprocess.CompletedProcess[str]:
    def lower() -> None:
        resource.setrlimit(resource.RLIMIT_NOFILE, (limit, limit))

    return up(*args, preexec_fn=lower)


@pytest.mark.slow
def test_the_descriptor_limit_is_named_and_force_overrides_it(tmp_path: Path) -> None:
    need = _launch(4).descriptors()
    limit = need - 4  # below the guard's estimate, far above what a 4-agent run really uses (~35)
    args = ["--duration", "0.3", "--no-figures", "--out", str(tmp_path / "fd")]
    refused = _up_with_fd_limit(limit, *args, "--run", "t-fd")
    assert refused.returncode == 2, refused.stdout + refused.stderr
    assert "RLIMIT_NOFILE" in refused.stderr and str(limit) in refused.stderr, refused.stderr
    try:
        forced = _up_with_fd_limit(limit, *args, "--run", "t-fd-force", "--force")
    finally:
        kill_run("t-fd-force")
    assert forced.returncode == 0, forced.stdout + forced.stderr
    assert "warning: --force" in forced.stderr


def test_what_each_guard_names() -> None:
    assert guards.problems(_launch(3), ROOMY) == []
    small = guards.Machine(
        mem_available=2 * 1024**3, nofile_soft=256, nofile_hard=256, threads=200, ephemeral_ports=500
    )
    found = " | ".join(guards.problems(_launch(100, mesh=True), small))
    for limit in ("MemAvailable", "RLIMIT_NOFILE", "RLIMIT_NPROC", "ip_local_port_range"):
        assert limit in found, found
    many = guards.problems(_launch(6000, mesh=True), guards.Machine(None, None, None, None, None))
    assert len(many) == 1 and "listen ports" in many[0]


def test_force_returns_what_it_overrode_and_join_launches_no_agents() -> None:
    tight = guards.Machine(
        mem_available=1024**3, nofile_soft=1 << 16, nofile_hard=1 << 16, threads=None, ephemeral_ports=None
    )
    with pytest.raises(guards.GuardError, match="--force"):
        guards.check(_launch(50), machine=tight)
    assert guards.check(_launch(50), force=True, machine=tight)
    joined = guards.Launch(agents=0, run_agents=50, router=False, recorder=False, view=False, mesh=False)
    assert guards.check(joined, machine=tight) == []


@pytest.mark.parametrize("flags", [["--h", "1e-12"], ["--h", "1e-7", "--duration", "1000"]])
def test_too_many_steps_are_refused_with_one_line_before_anything_starts(tmp_path: Path, flags: list[str]) -> None:
    out = tmp_path / "steps"
    res = up(*flags, "--run", "t-steps", "--out", str(out), timeout=120)
    assert res.returncode == 2, res.stdout + res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, lines
    assert (
        lines[0].startswith(f"error: --h {float(flags[1]):g} --duration ")
        and "steps, more than the 10,000,000" in lines[0]
    )
    assert "--force" in lines[0]
    assert not out.exists() and not processes_of("t-steps")


def test_what_the_work_guard_names(tmp_path: Path) -> None:
    dev = os.stat(tmp_path).st_dev
    roomy = {dev: 1 << 50}
    assert guards.work_problems(guards.Work(4, 1e-3, 10.0, tmp_path / "run.mcap", tmp_path), roomy) == []
    (steps,) = guards.work_problems(guards.Work(4, 1e-12, 10.0), roomy)
    assert steps == "--h 1e-12 --duration 10: 10,000,000,000,000 steps, more than the 10,000,000 a run may have"
    (agent_steps,) = guards.work_problems(guards.Work(1001, 1e-3, 1000.0), roomy)
    assert agent_steps.endswith("1001 agents: 1,001,000,000 agents x steps, more than the 100,000,000 a run may have")
    # 4 agents x 10^6 steps: 0.8 GB of recording + 1.6 GB of trajectories.csv on the same disk
    work = guards.Work(4, 1e-3, 1000.0, tmp_path / "run.mcap", tmp_path / "out")
    (disk,) = guards.work_problems(work, {dev: 1 << 30})
    assert disk == (
        f"--h 0.001 --duration 1000 with 4 agents: the outputs need about 2.2 GiB but {tmp_path}, "
        f"{tmp_path / 'out'} has 1.0 GiB free"
    )
    with pytest.raises(guards.GuardError, match="--force to run anyway"):
        guards.check_work(work, disk={dev: 1 << 30})
    assert guards.check_work(work, force=True, disk={dev: 1 << 30}) == [disk]


@pytest.mark.parametrize("command", ["reference", "sweep", "compose"])
def test_every_command_that_runs_a_scenario_bounds_its_steps(tmp_path: Path, command: str) -> None:
    extra = ["--out", str(tmp_path / "c.yaml")] if command == "compose" else []
    res = subprocess.run(
        [sys.executable, "-m", "orchestrator", command, "--h", "1e-12", *extra],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 2, res.stdout + res.stderr
    assert res.stderr.strip().splitlines() == [
        "error: --h 1e-12 --duration 10: 10,000,000,000,000 steps, more than the 10,000,000 a run may have; "
        "ask for less work, or --force to run anyway"
    ]
    assert not (tmp_path / "c.yaml").exists()


def test_the_docs_quote_the_guards_as_the_code_words_them() -> None:
    """The messages and figures docs/reference/commands.md quotes are those the code makes."""
    text = (REPO / "docs" / "reference" / "commands.md").read_text()
    machine = guards.Machine(
        mem_available=int(22.9 * 1024**3), nofile_soft=None, nofile_hard=None, threads=None, ephemeral_ports=None
    )
    (memory,) = guards.problems(guards.Launch(1001, 1001, router=True, recorder=True, view=False, mesh=False), machine)
    with pytest.raises(guards.GuardError) as steps:
        guards.check_work(guards.Work(4, 1e-12, 10.0))
    quoted = [
        f"`{memory}; use fewer agents, or --force to launch anyway`",
        f"`{steps.value}`",
        f"({guards.AGENT_PSS // guards.MIB} MiB: ",
        f"growing by {guards.ROUTER_RSS_PER_AGENT / guards.MIB:g} MiB per agent",
        f"at most {guards.MAX_STEPS:,} steps and {guards.MAX_AGENT_STEPS:,}",
        f"(~{guards.RECORDING_BYTES_PER_AGENT_STEP} B of recording and ~{guards.CSV_BYTES_PER_AGENT_STEP} B",
    ]
    assert guards.RECORDER_RSS_PER_AGENT == guards.ROUTER_RSS_PER_AGENT
    for snippet in quoted:
        assert snippet in text, snippet
