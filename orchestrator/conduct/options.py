"""How a swarm run is carried out: the options of :func:`orchestrator.run` and of ``up``, one per flag.

The scenario (what runs) is chosen apart, by :class:`~orchestrator.launch.scenario_choice.ScenarioChoice`;
these options say how it runs: where the outputs go, the network, the recorder, timeouts, security.
Field names are the flags' names (``no_record`` is ``--no-record``), so errors name the flag.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal

if TYPE_CHECKING:
    from orchestrator.launch.security import SecurityChoice

DEFAULT_MAX_LATE = 0.01
"""Largest share of late (deadline-missing) steps of any agent for a realtime run to count."""

Network = Literal["router", "mesh"]
RecorderHome = Literal["router", "process"]


@dataclass(frozen=True)
class RunOptions:
    """The options of one swarm run (defaults: those of ``up``)."""

    run: str | None = None  # run id; default <scenario>-<random>
    out: str | Path | None = None  # output folder; default runs/<run>
    record: str | Path | None = None  # MCAP path; default <out>/run.mcap
    no_record: bool = False  # an external recorder records (e.g. a container)
    recorder: RecorderHome = "router"  # the run's own recorder inside the router's process, or its own
    connect: str | None = None  # an existing Zenoh router instead of the run's own
    network: Network = "router"  # every process a client of the router, or a full mesh of peers
    join: bool = False  # the agents are already running (containers, other hosts)
    ready_timeout: float = 60.0  # seconds to wait for the next agent to be ready
    launch_window: int | None = None  # agents starting at once (None: per core; 0: all at once)
    hang_timeout: float = 5.0  # seconds without progress that are a fault
    no_figures: bool = False  # skip the PNG figures
    force: bool = False  # launch even when the resource guards refuse
    view: bool = False  # stream a live Rerun view
    rt_priority: int | None = None  # realtime: SCHED_FIFO priority where permitted, else nice -N; None: auto_priority
    max_late: float = DEFAULT_MAX_LATE  # realtime: the largest share of late steps for a valid result
    insecure: bool = False  # no credentials, TLS or access control
    credentials: str | Path | None = None  # a credentials folder made beforehand

    @property
    def security(self) -> SecurityChoice:
        from orchestrator.launch.security import SecurityChoice  # its credentials' crypto, only when asked

        return SecurityChoice(self.insecure, self.credentials)

    @property
    def external(self) -> bool:
        """The agents are not this run's children (``--connect`` or ``--join``)."""
        return bool(self.connect or self.join)

    @property
    def mesh(self) -> bool:
        """A mesh of peers (``--network mesh`` without ``--connect``)."""
        return self.network == "mesh" and self.connect is None

    def replace(self, **changes: object) -> RunOptions:
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]
