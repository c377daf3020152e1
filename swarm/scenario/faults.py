"""Robots that fail and join: the faults of a run, on the step grid.

A :class:`Fault` takes one agent *out* of the swarm for the steps ``start <= k < end`` (``end``
None: to the end of the run). While an agent is out, every edge to or from it is removed from the
graph in force (:meth:`swarm.network.graphs.Graph.without`): its neighbours unsubscribe from it and it
subscribes to no one.
What the agent itself does while out depends on the kind:

``isolate``  it keeps running its controller (with no neighbours) and its plant;
``freeze``   its process stays but computes and sends nothing; its plant holds still and goes on from
             the held state at ``end`` (the FMU is instantiated again at the new start time);
``crash``    the orchestrator kills its process; with ``end``, a new process joins at ``end`` from the
             held state (a fresh controller);
``join``     a follower that starts late: out from 0 until ``end``, then a new process from the
             scenario's initial state;
``lost``     nobody planned it: the agent's process died (``run.on_agent_loss = "continue"``); out
             from the hold after the loss to the end.

The scenario's ``[[faults]]`` tables and the followers' ``join`` field are parsed here
(:func:`parse`); the run-time planner and the reference runner read :attr:`Scenario.faults`.
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

KINDS = ("crash", "freeze", "isolate")  # what a [[faults]] table may name
JOIN = "join"
LOST = "lost"
_FAULT_KEYS = frozenset({"at", "agent", "kind", "until"})


class LossPolicy(enum.StrEnum):
    """``run.on_agent_loss``: what an unplanned loss of an agent (its process died) does to the run.
    ``stop``: the run stops with a fault; ``continue``: the agent is ``lost``, out to the end, and the
    run goes on without it. A member is the plain string to ``==``, ``json.dumps`` and f-strings."""

    STOP = "stop"
    CONTINUE = "continue"


@dataclass(frozen=True)
class Fault:
    """Agent ``agent`` is out for ``start <= k < end`` (``end`` None: to the end)."""

    agent: int
    kind: str  # crash | freeze | isolate | join | lost
    start: int
    end: int | None = None

    def out_at(self, k: int) -> bool:
        return self.start <= k and (self.end is None or k < self.end)

    @property
    def stepping(self) -> bool:
        """Whether the agent's robot still steps while out (only when isolated)."""
        return self.kind == "isolate"

    def describe(self, h: float) -> str:
        until = f" until t = {self.end * h:g} s" if self.end is not None else ""
        if self.kind == JOIN:
            return f"agent {self.agent} joins at t = {(self.end or 0) * h:g} s"
        return f"agent {self.agent} {self.kind} at t = {self.start * h:g} s{until}"


@dataclass(frozen=True)
class FaultEvent:
    """A fault that begins (``begin``) or ends at ``step``: the event recorded for it is
    ``out`` when an agent goes out and ``back`` when it comes (back) in (a late joiner has only
    ``back``: it was out from the start)."""

    step: int
    fault: Fault
    begin: bool

    @property
    def kind(self) -> str:
        return "out" if self.begin else "back"


class FaultError(ValueError):
    """Faults that cannot be applied (e.g. a second fault for an agent that is out)."""


def out_at(faults: Iterable[Fault], k: int) -> frozenset[int]:
    """The agents that are out at step ``k``."""
    return frozenset(f.agent for f in faults if f.out_at(k))


def fault_of(faults: Iterable[Fault], agent: int, k: int) -> Fault | None:
    """The fault that has ``agent`` out at step ``k``, if any."""
    return next((f for f in faults if f.agent == agent and f.out_at(k)), None)


def events_at(faults: Iterable[Fault], k: int) -> list[FaultEvent]:
    """The faults that begin or end at step ``k`` (a join begins at 0: only its end is an event)."""
    out = []
    for f in faults:
        if f.start == k and f.kind != JOIN:
            out.append(FaultEvent(k, f, True))
        if f.end == k:
            out.append(FaultEvent(k, f, False))
    return sorted(out, key=lambda e: (e.fault.agent, e.begin))


def breakpoints(faults: Iterable[Fault], n_steps: int) -> set[int]:
    """The steps ``0 < k < n_steps`` at which the set of out agents changes."""
    steps = {s for f in faults for s in (f.start, f.end) if s is not None}
    return {s for s in steps if 0 < s < n_steps}


def _span(f: Fault) -> str:
    return f"steps {f.start}..{f.end if f.end is not None else 'end'}"


def check_added(faults: Sequence[Fault], new: Fault) -> None:
    """Raise :class:`FaultError` when ``new`` overlaps a fault of the same agent."""
    for f in faults:
        if f.agent == new.agent and (new.end is None or f.start < new.end) and (f.end is None or new.start < f.end):
            raise FaultError(f"agent {new.agent}: a {new.kind} at {_span(new)} overlaps its {f.kind} at {_span(f)}")


# --- what a run says about them --------------------------------------------------------------


def format_out(intervals: Mapping[str, Sequence[Mapping[str, Any]]]) -> str:
    """One line for the terminal: when each agent that was out was out (:func:`out_intervals`)."""
    parts = [
        f"agent {i} {o['kind']} {o['from_s']:g}-{'end' if o['until_s'] is None else format(o['until_s'], 'g')} s"
        for i, spans in intervals.items()
        for o in spans
    ]
    return "out of the swarm: " + ("; ".join(parts) if parts else "nobody")


def out_intervals(faults: Iterable[Fault], n_agents: int, h: float, n_steps: int) -> dict[str, list[dict[str, Any]]]:
    """Per agent, when it was out: ``{"2": [{"kind", "from_s", "until_s", "from_step", "until_step"}]}``
    (``until`` None: to the end), for ``metrics.json``."""
    out: dict[str, list[dict[str, Any]]] = {str(i): [] for i in range(n_agents)}
    for f in sorted(faults, key=lambda f: (f.agent, f.start)):
        end = f.end if f.end is not None and f.end < n_steps else None
        out[str(f.agent)].append(
            {
                "kind": f.kind,
                "from_step": f.start,
                "until_step": end,
                "from_s": f.start * h,
                "until_s": end * h if end is not None else None,
            }
        )
    return out


# --- scenario parsing ----------------------------------------------------------------------------

Fail = Callable[[str, str, Any], Exception]


def _seconds(value: Any, where: str, h: float, fail: Fail) -> int:
    """A time in seconds on the step grid, as a step."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
        raise fail(where, "must be a finite number of seconds", value)
    k = round(float(value) / h)
    if abs(k * h - float(value)) > 1e-6 * h + 1e-12:
        raise fail(where, f"must lie on the step grid (a multiple of h = {h:g} s)", value)
    return int(k)


def parse(raw: Any, joins: Mapping[int, Any], n_agents: int, h: float, n_steps: int, fail: Fail) -> tuple[Fault, ...]:
    """The faults of a scenario: its ``[[faults]]`` tables and the followers' ``join`` fields.

    ``joins`` maps a follower id to its raw ``join`` value; ``fail(where, problem, value)`` makes the
    scenario error naming the field and the offending value.
    """
    duration = n_steps * h
    faults: list[tuple[str, Fault]] = []
    for agent, value in sorted(joins.items()):
        where = f"followers[{agent - 1}].join"
        k = _seconds(value, where, h, fail)
        if not 0 < k < n_steps:
            raise fail(where, f"must be inside the run, 0 < join < {duration:g} s", value)
        faults.append((where, Fault(agent, JOIN, 0, k)))
    if raw is None:
        raw = []
    if not isinstance(raw, list):
        raise fail("faults", "must be an array of tables [[faults]]", raw)
    for n, spec in enumerate(raw):
        where = f"faults[{n}]"
        if not isinstance(spec, Mapping):
            raise fail(where, "must be a table {at, agent, kind, until}", spec)
        unknown = sorted(set(spec) - _FAULT_KEYS)
        if unknown:
            raise fail(f"{where}.{unknown[0]}", "unknown key; known: agent, at, kind, until", spec[unknown[0]])
        for key in ("at", "agent", "kind"):
            if key not in spec:
                raise fail(f"{where}.{key}", "missing field", None)
        agent = spec["agent"]
        if isinstance(agent, bool) or not isinstance(agent, int) or not 0 <= agent < n_agents:
            raise fail(f"{where}.agent", f"must be an agent id 0..{n_agents - 1}", agent)
        kind = spec["kind"]
        if kind == JOIN:
            raise fail(
                f"{where}.kind",
                f"a follower that joins late says so itself: followers[i].join = "
                f"<seconds>; a fault is one of {', '.join(KINDS)}",
                kind,
            )
        if kind not in KINDS:
            raise fail(f"{where}.kind", f"must be one of {', '.join(KINDS)}", kind)
        start = _seconds(spec["at"], f"{where}.at", h, fail)
        if not 0 < start < n_steps:
            raise fail(
                f"{where}.at",
                f"must be inside the run, 0 < at < {duration:g} s "
                "(a follower out from the start is one that joins later: followers[i].join)",
                spec["at"],
            )
        end = None
        if "until" in spec:
            end = _seconds(spec["until"], f"{where}.until", h, fail)
            if end <= start:
                raise fail(f"{where}.until", f"must be after at = {spec['at']!r} s", spec["until"])
            if end >= n_steps:
                raise fail(
                    f"{where}.until",
                    f"must be before the end of the run ({duration:g} s); leave it "
                    "out for a fault that lasts to the end",
                    spec["until"],
                )
        fault = Fault(agent, kind, start, end)
        for other_where, other in faults:
            try:
                check_added([other], fault)
            except FaultError:
                raise fail(
                    where,
                    f"overlaps {other_where} ({other.describe(h)}): one fault of agent {agent} at a time",
                    fault.describe(h),
                ) from None
        faults.append((where, fault))
    return tuple(sorted((f for _, f in faults), key=lambda f: (f.start, f.agent)))


def loss_policy(value: Any, fail: Fail) -> LossPolicy:
    """``run.on_agent_loss``: what an unplanned loss of an agent does (default ``stop``)."""
    if value not in tuple(LossPolicy):
        raise fail("run.on_agent_loss", f"must be one of {', '.join(repr(p.value) for p in LossPolicy)}", value)
    return LossPolicy(value)
