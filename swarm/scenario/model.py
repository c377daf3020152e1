"""Scenario files (TOML): the model of a run and its validation.

A scenario describes the agents (leader + followers, their plant FMU, initial states, formation
offsets, disturbances), the graph set and switching schedule, the controller and its parameters,
the network impairments, the step ``h``, the duration and the seed. The format is documented in
the docs (docs/reference/scenario.md); ``scenarios/paper.toml`` is the paper's section 6.

Every validation error is a :class:`ScenarioError` whose message names the file, the field and
the offending value, e.g. ``paper.toml: followers[2].initial[3]: must be finite (got nan)``.

Variants: a table ``[variants.NAME]`` is deep-merged onto the scenario when that variant is
selected (``load(path, variants=["formation"])``): tables are merged key by key, a list of tables
is merged entry by entry when both have the same length, any other value is replaced.
"""

from __future__ import annotations

import copy
import enum
import hashlib
import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any

from swarm import files
from swarm.control import plugins
from swarm.network.graphs import Graph
from swarm.network.impairments import NetworkSpec
from swarm.network.radio import RadioSpec
from swarm.network.schedule import Schedule
from swarm.scenario import faults as faults_mod
from swarm.scenario import overrides
from swarm.scenario import paths as scenario_paths
from swarm.scenario.agent_spec import BUILTIN_PLANTS, AgentSpec, ControllerSpec, PlantSpec, consensus_size, to_consensus
from swarm.scenario.faults import Fault, LossPolicy
from swarm.scenario.sections import (
    check_assumption_6,
    parse_agent,
    parse_graphs,
    parse_network,
    parse_plants,
    parse_radio,
    parse_schedule,
)
from swarm.scenario.tables import ScenarioError, TableReader


class Clock(enum.StrEnum):
    """``run.clock``: how the agents step. ``lockstep``: each step waits for the orchestrator's hold
    (the same numbers on any machine); ``realtime``: at the wall clock's pace (times ``rtf``), late
    steps counted. A member is the plain string to ``==``, ``json.dumps`` and f-strings."""

    LOCKSTEP = "lockstep"
    REALTIME = "realtime"


# What a scenario file may hold at its top level ([study] is read by the sweep, [docker] by compose).
TOP_LEVEL_KEYS = frozenset(
    {
        "run",
        "leader",
        "followers",
        "graphs",
        "schedule",
        "controller",
        "network",
        "plants",
        "faults",
        "variants",
        "study",
        "docker",
        "selected_variants",
    }
)
INTERNAL_KEYS = frozenset({"selected_variants"})

# What a scenario file may hold at its top level ([study] is read by the sweep, [docker] by compose).


@dataclass(frozen=True)
class Scenario:
    name: str
    source: str
    h: float
    duration: float
    seed: int
    agents: tuple[AgentSpec, ...]
    graphs: tuple[Graph, ...]
    schedule: Schedule
    controller: ControllerSpec
    network: NetworkSpec
    clock: Clock = Clock.LOCKSTEP
    rtf: float = 1.0
    raw: Mapping[str, Any] = field(default_factory=dict)
    radio: RadioSpec | None = None  # [network.radio]: the graph follows the positions (swarm.network.radio)
    faults: tuple[Fault, ...] = ()  # [[faults]] and the followers' join (swarm.scenario.faults), by start step
    on_agent_loss: LossPolicy = LossPolicy.STOP  # an unplanned loss of an agent: stop the run or continue without it

    @property
    def n_steps(self) -> int:
        return int(round(self.duration / self.h))

    @property
    def n_followers(self) -> int:
        return len(self.agents) - 1

    @property
    def leader(self) -> AgentSpec:
        return self.agents[0]

    @property
    def followers(self) -> tuple[AgentSpec, ...]:
        return self.agents[1:]

    def fingerprint(self) -> str:
        """A short hash of what the run computes (the table without variants, clock and rtf).

        Agents report it when ready, so an orchestrator joining running agents can tell that
        they all run the same scenario as itself. A user controller file and plant FMUs count by
        their content, not their path (:func:`swarm.scenario.paths.portable`).
        """
        return self._fingerprint

    @cached_property
    def _fingerprint(self) -> str:
        table = {k: v for k, v in self.raw.items() if k not in ("variants", "selected_variants")}
        table["run"] = {k: v for k, v in dict(table.get("run", {})).items() if k not in ("clock", "rtf")}
        table = scenario_paths.portable(table, self.controller.source_digest)
        text = json.dumps(table, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def graph_at(self, k: int) -> Graph:
        return self.graphs[self.schedule.graph_at(k)]

    def max_delay_steps(self) -> int:
        """The largest delay any sample can have, in steps (the radio's distance delay included)."""
        extra = 0
        if self.radio is not None and self.radio.delay_per_m > 0:
            extra = math.ceil(self.radio.max_extra_delay() / self.h) + 1
        return self.network.max_delay_steps(self.h) + extra

    def min_delay_steps(self) -> int:
        """The smallest delay any sample can have, in steps (the radio only adds delay)."""
        return self.network.min_delay_steps(self.h)

    def with_overrides(
        self,
        *,
        h: float | None = None,
        duration: float | None = None,
        seed: int | None = None,
        network: Mapping[str, Any] | None = None,
        controller: str | None = None,
        clock: str | None = None,
        rtf: float | None = None,
    ) -> Scenario:
        """The same scenario with command-line overrides applied and re-validated.

        ``network`` is deep-merged into the ``[network]`` table (e.g. ``{"delay": 0.02}``).
        """
        run = {"h": h, "duration": duration, "seed": seed, "clock": clock, "rtf": rtf}
        raw = with_overrides(self.raw, run=run, controller=controller, network=network)
        return from_dict(raw, self.source)


def with_overrides(
    table: Mapping[str, Any],
    *,
    run: Mapping[str, Any] | None = None,
    controller: str | None = None,
    network: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """A copy of a scenario table with command-line style overrides (``None`` values are skipped).

    ``run`` entries replace those of ``[run]``; ``controller`` replaces ``controller.kind``; ``network``
    is merged into ``[network]``, its ``links`` appended to the scenario's per-link overrides.
    """
    out = copy.deepcopy(dict(table))
    out["run"] = {**out.get("run", {}), **{k: v for k, v in (run or {}).items() if v is not None}}
    if controller is not None:
        out.setdefault("controller", {})["kind"] = controller
    if network:
        net = dict(network)
        links = net.pop("links", [])
        merged = merge_tables(dict(out.get("network", {})), net)
        if links:
            merged["links"] = [*merged.get("links", []), *links]
        out["network"] = merged
    return out


# --- variants ---------------------------------------------------------------------------------


def _tables(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, Mapping) for v in value)


def merge_tables(base: dict[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in over.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = merge_tables(dict(out[key]), value)
        elif _tables(value) and _tables(out.get(key)) and len(value) == len(out[key]):
            out[key] = [merge_tables(dict(a), b) for a, b in zip(out[key], value, strict=True)]
        else:
            out[key] = copy.deepcopy(value)
    return out


def apply_variants(data: Mapping[str, Any], variants: list[str], source: str) -> dict[str, Any]:
    out = {k: v for k, v in data.items() if k != "variants"}
    known = data.get("variants", {})
    for name in variants:
        if name not in known:
            known_list = ", ".join(sorted(known)) or "none"
            raise ScenarioError(f"{source}: variants.{name}: no such variant; known: {known_list}")
        out = merge_tables(out, known[name])
    out["variants"] = known
    out["selected_variants"] = list(variants)
    return out


def from_dict(data: Mapping[str, Any], source: str = "<scenario>", *, load_controller: bool = True) -> Scenario:
    """Validate a parsed scenario table (variants already applied).

    File paths still relative here (the scenario's own were anchored to its folder by :func:`load`)
    are taken relative to the working directory; the scenario's ``raw`` table holds them absolute.
    ``load_controller=False`` takes ``controller.kind`` as it is, without loading (or checking) the class:
    for looking at a recorded run, whose controller file may be gone.
    """
    ctx = TableReader(source)
    data = scenario_paths.anchor(data, Path.cwd())
    unknown = sorted(set(data) - TOP_LEVEL_KEYS)
    if unknown:
        raise ctx.fail(unknown[0], f"unknown table or key; known: {', '.join(sorted(TOP_LEVEL_KEYS - INTERNAL_KEYS))}")
    run = ctx.table(data, "run", "")
    h = ctx.number(run, "h", "run.", positive=True)
    duration = ctx.number(run, "duration", "run.", positive=True)
    if duration < h:
        raise ctx.fail("run.duration", f"must be at least one step h = {h}", duration)
    seed = ctx.integer(run, "seed", "run.", default=0)
    clock = ctx.string(run, "clock", "run.", default=Clock.LOCKSTEP)
    if clock not in tuple(Clock):
        raise ctx.fail("run.clock", "must be 'lockstep' or 'realtime'", clock)
    rtf = ctx.number(run, "rtf", "run.", default=1.0, positive=True)
    on_agent_loss = faults_mod.loss_policy(run.get("on_agent_loss", LossPolicy.STOP), ctx.fail)

    plants = parse_plants(ctx, data)
    leader = parse_agent(ctx, ctx.table(data, "leader", ""), "leader", 0, plants, "wmr")
    followers_raw = data.get("followers")
    if not isinstance(followers_raw, list) or not followers_raw:
        raise ctx.fail("followers", "must be a non-empty array of tables [[followers]]", followers_raw)
    followers = tuple(parse_agent(ctx, f, f"followers[{n}]", n + 1, plants, "wmr") for n, f in enumerate(followers_raw))
    agents = (leader, *followers)
    if "join" in data["leader"]:
        raise ctx.fail(
            "leader.join", "the leader cannot join late (it is the root of every graph)", data["leader"]["join"]
        )
    joins = {n + 1: f["join"] for n, f in enumerate(followers_raw) if "join" in f}
    faults = faults_mod.parse(data.get("faults"), joins, len(agents), h, int(round(duration / h)), ctx.fail)
    sizes = {a.id: consensus_size(a.plant) for a in agents}
    if len(set(sizes.values())) > 1:
        raise ctx.fail("followers", f"all agents must share the consensus-state size, got {sizes} (agent: size)")

    radio = parse_radio(ctx, data, h)
    if radio is None:
        graph_set = parse_graphs(ctx, data, len(followers))
        check_assumption_6(ctx, graph_set)
        schedule = parse_schedule(ctx, data, graph_set, h, duration)
    else:
        for key in ("graphs", "schedule"):
            if key in data:
                raise ctx.fail(key, "cannot be given with [network.radio]: the graph follows the agents' positions")
        graph_set, schedule = (), Schedule(((0, 0),))

    ctrl = ctx.table(data, "controller", "")
    kind = ctx.string(ctrl, "kind", "controller.")
    params = {k: v for k, v in ctrl.items() if k != "kind"}
    digest = None
    if load_controller:
        try:
            ref = plugins.resolve(kind)
        except plugins.PluginError as exc:
            raise ctx.fail("controller.kind", str(exc), kind) from None
        try:
            plugins.validate(ref, params)
        except ValueError as exc:
            raise ctx.fail("controller", str(exc)) from None
        kind = ref.kind
        digest = scenario_paths.file_digest(ref.source, files.CONTROLLER) if ref.source is not None else None

    network = parse_network(ctx, data, len(agents), h)
    return Scenario(
        name=ctx.string(run, "name", "run.", default=Path(source).stem),
        source=source,
        h=h,
        duration=duration,
        seed=seed,
        agents=agents,
        graphs=graph_set,
        schedule=schedule,
        controller=ControllerSpec(kind, params, digest),
        network=network,
        clock=Clock(clock),
        rtf=rtf,
        raw=copy.deepcopy(dict(data)),
        radio=radio,
        faults=faults,
        on_agent_loss=on_agent_loss,
    )


def read_table(path: str | Path) -> dict[str, Any]:
    """The TOML table of a scenario file (a regular file within :data:`swarm.files.SCENARIO`'s limit)."""
    try:
        text = files.read_text(path, files.SCENARIO)
    except files.InputFileError as exc:
        raise ScenarioError(str(exc)) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{Path(path).name}: not valid TOML: {exc}") from None


def read_scenario_table(path: str | Path) -> dict[str, Any]:
    """The table of a scenario file with its ``extends`` chain merged in (:mod:`swarm.scenario.overrides`)."""
    return overrides.extended(Path(path), read_table, scenario_paths.anchor, merge_tables)


def load(path: str | Path, variants: list[str] | None = None) -> Scenario:
    """Read (following ``extends``), merge the selected variants into, and validate a scenario file."""
    path = Path(path)
    source = path.name
    data = read_scenario_table(path)
    table = scenario_paths.anchor(apply_variants(data, variants or [], source), path.resolve().parent)
    scenario = from_dict(table, source)
    return replace(scenario, source=str(path))


__all__ = [
    "BUILTIN_PLANTS",
    "AgentSpec",
    "ControllerSpec",
    "PlantSpec",
    "Scenario",
    "ScenarioError",
    "apply_variants",
    "consensus_size",
    "from_dict",
    "load",
    "read_table",
    "merge_tables",
    "to_consensus",
    "with_overrides",
]
