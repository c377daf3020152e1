"""The memory of a running swarm, sampled from ``/proc``: what each process of a run holds.

RSS counts every page a process maps, the shared libraries too (numpy's, Zenoh's, Python's own
are the same file pages in every agent); PSS splits each shared page between the processes that
map it, so the agents' PSS added up is what the swarm really costs the machine. Each sample reads
every process of the run once; the figures are the peaks over the samples.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from orchestrator.launch import procfs


@dataclass
class RunMemory:
    """Peaks of the memory of one run's processes (MB)."""

    rss: dict[str, float] = field(default_factory=lambda: {"agent": 0.0, "recorder": 0.0, "router": 0.0})
    agent_rss: dict[int, float] = field(default_factory=dict)  # peak per agent process (pid)
    agent_pss: dict[int, float] = field(default_factory=dict)  # peak per agent process (pid)
    agent_pss_sum: float = 0.0  # the largest sum of the agents' PSS in one sample
    max_rss: float = 0.0  # the largest RSS of any process of the run (the orchestrator's included)
    max_rss_of: str = ""

    def sample(self, roles: dict[int, str]) -> None:
        """Read every process of ``roles`` (pid -> ``agent<i>``, ``router``, ``recorder``, ...) once."""
        pss_sum = 0.0
        for pid, name in roles.items():
            rss = procfs.memory_mb(pid)
            if rss > self.max_rss:
                self.max_rss, self.max_rss_of = rss, name
            role = "agent" if name.startswith("agent") else name
            self.rss[role] = max(self.rss.get(role, 0.0), rss)
            if role == "agent":
                pss = procfs.memory_mb(pid, "Pss:", "smaps_rollup")
                self.agent_rss[pid] = max(self.agent_rss.get(pid, 0.0), rss)
                self.agent_pss[pid] = max(self.agent_pss.get(pid, 0.0), pss)
                pss_sum += pss
        self.agent_pss_sum = max(self.agent_pss_sum, pss_sum)

    @property
    def agent_rss_mean(self) -> float:
        """The mean over the agent processes of each one's peak RSS."""
        return sum(self.agent_rss.values()) / len(self.agent_rss) if self.agent_rss else 0.0

    @property
    def agent_pss_mean(self) -> float:
        """The mean over the agent processes of each one's peak PSS."""
        return sum(self.agent_pss.values()) / len(self.agent_pss) if self.agent_pss else 0.0
