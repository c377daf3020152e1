"""Resource guards: a launch this machine cannot hold is refused before anything starts."""

from __future__ import annotations

import resource
import subprocess
from pathlib import Path

import pytest

from orchestrator.launch import guards
from tests.support import kill_run, processes_of, up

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
