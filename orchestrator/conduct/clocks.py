"""The two clocks of a conducted run: how time is granted to the swarm.

Lockstep (:func:`run_lockstep`): the conductor wires the first graph (epoch 1), then grants the
swarm up to the next hold of the plan (:class:`swarm.network.rewiring.Planner`), waits until every agent
has REACHED it (the status carries the agent's z there), lets the planner decide from those z
(radio links), announces what it decided (impairments, the next graph) and grants again. Nothing
central runs per step.

Realtime (:func:`run_realtime`): one grant with the wall-clock start time (again for every process
started late); every hold is decided and announced 50 ms of wall time ahead of its step (radio
links from the z of the latest telemetry), the faults' commands 250 ms ahead of theirs, each naming
its step; the agents switch, freeze and go on at those steps, and a crash's SIGKILL happens when
the wall clock reaches its step.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial

from orchestrator.conduct.conductor import Conductor
from swarm.scenario.faults import FaultEvent
from swarm.scenario.model import Scenario


class WallClock:
    """The realtime clock's steps in wall time: step ``k`` begins at ``start + k * period``."""

    LIVE = 0.1  # s of wall time between a live impairment request and the step it is applied from
    FAULT_LEAD = 0.25  # s of wall time between a fault's commands and their step (a loaded machine's latency)

    def __init__(self, scenario: Scenario, lead_wall: float) -> None:
        self.start = time.time() + 0.5
        self.period = scenario.h / scenario.rtf
        self.ahead = math.ceil(lead_wall / self.period)  # steps of wall time before each hold
        self.fault_ahead = math.ceil(self.FAULT_LEAD / self.period)
        self.live = math.ceil(self.LIVE / self.period)

    def step_at(self, t: float) -> int:
        return max(0, int((t - self.start) / self.period))

    def time_of(self, k: int) -> float:
        return self.start + k * self.period

    def decide_at(self, hold: int) -> float:
        """When the hold at ``hold`` is decided and announced."""
        return self.time_of(max(0, hold - self.ahead))

    def command_at(self, k: int) -> float:
        """When the commands of the faults that begin or end at ``k`` go out."""
        return self.time_of(max(0, k - self.fault_ahead))


@dataclass
class Pacing:
    """How far a realtime run has got: the commands sent, the holds decided, the faults to act on."""

    clock: WallClock
    commanded: int = 0  # the last step whose fault commands went out
    decided: int = 0  # the last hold decided
    due: list[tuple[int, list[FaultEvent]]] = field(default_factory=list)  # (step, faults to act on then)


def run_lockstep(c: Conductor, on_progress: Callable[[int], None] | None = None, window: int = 500) -> None:
    """Grant up to each hold of the plan, in windows of at most ``window`` steps (live
    impairment and fault requests are applied at the next window boundary)."""
    planner = c.planner
    n = planner.n_steps
    c.event("plan", 0, f"lead {c.lead} steps; holds at {planner.hold_steps()}")
    c.start()
    hold = 0
    while hold < n:
        hold = min(planner.next_stop(hold), (hold // window + 1) * window, n)
        c.grant(hold, lookahead=c.lookahead)
        computing = c.faults.computing(hold - 1)
        c.wait_for(
            f"every agent to reach step {hold}",
            partial(_all_reached, c, hold, computing),
        )
        c.progress_step = max(c.progress_step, hold)
        if on_progress:
            on_progress(hold)
        if hold == n:
            break
        c.faults.before_hold(hold)
        if hold in planner.hold_steps():
            held = planner.at_hold(hold, c.present_z())
            c.faults.apply(held.faults, hold)
            c.announce_held(held, hold, wait=True)
        else:
            c.apply_requests(hold)
    last = c.faults.computing(n - 1)
    c.wait_for("every agent to finish", lambda: all(c.agents[i].done for i in last - c.faults.absent))


def run_realtime(c: Conductor, on_progress: Callable[[int], None] | None = None, lead_wall: float = 0.05) -> None:
    """One grant (published again for every new process once it is READY); every hold of the
    plan is decided ahead of its step by ``lead_wall`` seconds of wall time at least (radio
    graphs from the positions the telemetry reported last), and the faults' commands go out
    ``WallClock.FAULT_LEAD`` ahead of their step, naming it (freeze, go on); a kill, a restart
    and the out/back records happen when the wall clock reaches the step
    (:mod:`orchestrator.conduct.fault_desk`). Live impairment requests are applied from a step
    ~100 ms of wall time ahead, fault requests from one ``FAULT_LEAD`` ahead."""
    c.start()
    pace = Pacing(WallClock(c.scenario, lead_wall))
    c.start_wall = pace.clock.start
    c.regrant()
    while _pace(c, pace, on_progress):
        pass
    c.wait_for(
        "every agent to finish",  # but the ones lost on the way (on_agent_loss = "continue")
        lambda: all(st.done for i, st in c.agents.items() if i not in c.faults.absent),
        timeout=max(c.hang_timeout, 5.0),
    )


def _all_reached(c: Conductor, hold: int, computing: set[int]) -> bool:
    """Every agent still computing (not absent) has reached step ``hold``."""
    return all(c.agents[i].reached >= hold for i in computing - c.faults.absent)


def _pace(c: Conductor, pace: Pacing, on_progress: Callable[[int], None] | None) -> bool:
    """One pass of the realtime loop: do what is due (one command or decision at a time), else
    sleep until something is; False once the run's last step is over."""
    clock, n, now = pace.clock, c.planner.n_steps, time.time()
    _tick(c, clock.step_at(now), pace, on_progress)
    while pace.due and clock.time_of(pace.due[0][0]) <= now:
        step, events = pace.due.pop(0)
        c.faults.act(events, step)
    change = c.faults.next_change(pace.commanded)
    if change is not None and clock.command_at(change) <= now:
        c.faults.announce(change)
        pace.commanded = change
        return True
    hold = c.planner.next_stop(pace.decided)
    if hold < n and clock.decide_at(hold) <= now:
        pace.due += _decide(c, hold, clock)
        pace.decided = hold
        return True
    if hold >= n and not pace.due and now >= clock.time_of(n):
        return False
    wake = min(
        clock.command_at(change) if change is not None else math.inf,
        clock.decide_at(hold) if hold < n else clock.time_of(n),
        clock.time_of(pace.due[0][0]) if pace.due else math.inf,
        now + 0.05,
    )
    time.sleep(max(0.0, wake - time.time()))
    return True


def _decide(c: Conductor, hold: int, clock: WallClock) -> list[tuple[int, list[FaultEvent]]]:
    """Realtime: decide and announce the hold at ``hold`` now; its faults, to act on at its step."""
    held = c.planner.at_hold(hold, c.present_z())
    c.announce_held(held, max(0, hold - clock.ahead), wait=False)
    return [(hold, held.faults)] if held.faults else []


def _tick(c: Conductor, step: int, pace: Pacing, on_progress: Callable[[int], None] | None) -> None:
    """Realtime, every 50 ms at most: faults of the run, progress, and what was asked for live."""
    c.raise_on_fault()
    if on_progress:
        on_progress(step)
    c.apply_requests(step + pace.clock.live)
    ahead = max(step + pace.clock.fault_ahead, pace.commanded + 1)  # its commands in time, after those sent
    c.faults.before_hold(ahead)  # agents lost since (out of the graph from there) and live requests
    c.faults.returns(ahead)
