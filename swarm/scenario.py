"""Scenario files (TOML): the model of a run and its validation.

A scenario describes the agents (leader + followers, their plant FMU, initial states, formation
offsets, disturbances), the graph set and switching schedule, the controller and its parameters,
the network impairments, the step ``h``, the duration and the seed. The format is documented in
the README ("Scenario files"); ``scenarios/paper.toml`` is the paper's section 6.

Every validation error is a :class:`ScenarioError` whose message names the file, the field and
the offending value, e.g. ``paper.toml: followers[2].initial[3]: must be finite (got nan)``.

Variants: a table ``[variants.NAME]`` is deep-merged onto the scenario when that variant is
selected (``load(path, variants=["formation"])``): tables are merged key by key, a list of tables
is merged entry by entry when both have the same length, any other value is replaced.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from swarm import faults as faults_mod
from swarm import graphs as graphs_mod
from swarm import scenario_paths, wmr
from swarm import schedule as schedule_mod
from swarm.control import plugins
from swarm.faults import Fault
from swarm.graphs import Graph, GraphError
from swarm.impairments import Burst, ImpairmentError, LinkParams, NetworkChange, NetworkSpec
from swarm.radio import MODELS as RADIO_MODELS
from swarm.radio import RadioSpec
from swarm.schedule import Schedule, ScheduleError
from swarm.signals import ZERO, Signal, Sine

# What a scenario file may hold at its top level ([study] is read by the sweep, [docker] by compose).
TOP_LEVEL_KEYS = frozenset({"run", "leader", "followers", "graphs", "schedule", "controller", "network", "plants",
                            "faults", "variants", "study", "docker", "selected_variants"})
INTERNAL_KEYS = frozenset({"selected_variants"})


class ScenarioError(ValueError):
    """A scenario that cannot be run; the message names file, field and value."""


@dataclass(frozen=True)
class PlantSpec:
    """How an agent's body maps onto an FMI 2.0 co-simulation FMU.

    ``fmu`` is ``builtin:NAME`` (built by ``plant_fmu``) or a path to any ``.fmu`` (made absolute;
    relative to the scenario file). ``model`` tells how plant outputs map to the consensus coordinates
    ``z``: ``wmr`` (eq. 31, outputs px, py, v, phi) or ``integrator`` (outputs are ``z`` already).
    ``validate``: a foreign FMU must pass ``fmpy.validation.validate_fmu`` (``plant_fmu.check``).
    """

    name: str
    fmu: str
    model: str
    control_inputs: tuple[str, ...]
    disturbance_inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    initial_parameters: tuple[str, ...]
    parameters: Mapping[str, float] = field(default_factory=dict)
    validate: bool = True


BUILTIN_PLANTS: dict[str, PlantSpec] = {
    "wmr": PlantSpec(
        name="wmr",
        fmu="builtin:wmr",
        model="wmr",
        control_inputs=("ua", "uw"),
        disturbance_inputs=("d1", "d2", "d3", "d4"),
        outputs=("px", "py", "v", "phi"),
        initial_parameters=("px0", "py0", "v0", "phi0"),
        parameters={"max_step": 1e-4},
    ),
    "single-integrator": PlantSpec(
        name="single-integrator",
        fmu="builtin:integrator_o1_n2",
        model="integrator",
        control_inputs=("u1", "u2"),
        disturbance_inputs=("d1", "d2"),
        outputs=("x1", "x2"),
        initial_parameters=("x1_0", "x2_0"),
        parameters={"max_step": 1e-4},
    ),
    "double-integrator": PlantSpec(
        name="double-integrator",
        fmu="builtin:integrator_o2_n2",
        model="integrator",
        control_inputs=("u1", "u2"),
        disturbance_inputs=("d1", "d2", "d3", "d4"),
        outputs=("x1", "x2", "x3", "x4"),
        initial_parameters=("x1_0", "x2_0", "x3_0", "x4_0"),
        parameters={"max_step": 1e-4},
    ),
}


def to_consensus(model: str, x: Sequence[float]) -> tuple[float, ...]:
    """Consensus coordinates z of plant outputs x: eq. (31) for a WMR, x itself otherwise."""
    return wmr.z_from_x(x) if model == "wmr" else tuple(float(v) for v in x)


def consensus_size(plant: PlantSpec) -> int:
    """Size of the consensus coordinates z: 4 for a WMR (eq. 31), else the number of outputs."""
    return 4 if plant.model == "wmr" else len(plant.outputs)


@dataclass(frozen=True)
class AgentSpec:
    """One robot. ``id`` 0 is the leader; followers are ``1..M``."""

    id: int
    plant: PlantSpec
    initial: tuple[float, ...]
    offset: tuple[float, ...] = ()  # formation offset p_i in consensus coordinates z (section 6)
    disturbance: tuple[Signal, ...] = ()
    inputs: tuple[Signal, ...] = ()  # the leader's own inputs (uF_d, omega_d for a WMR)

    @property
    def is_leader(self) -> bool:
        return self.id == 0

    @property
    def role(self) -> str:
        return "leader" if self.is_leader else "follower"

    def disturbance_bound(self) -> float:
        """``d̄_i`` of Assumption 4: a bound of ``||d_i||`` (2-norm of the component bounds)."""
        return float(math.hypot(*(s.bound() for s in self.disturbance)))


@dataclass(frozen=True)
class ControllerSpec:
    """``kind`` as resolved by :mod:`swarm.control.plugins` (a user file's path made absolute),
    the parameters, and ``source_digest``: the digest of a user controller's file (``None``: built in)."""

    kind: str
    params: Mapping[str, Any]
    source_digest: str | None = None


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
    clock: str = "lockstep"
    rtf: float = 1.0
    raw: Mapping[str, Any] = field(default_factory=dict)
    radio: RadioSpec | None = None  # [network.radio]: the graph follows the positions (swarm.radio)
    faults: tuple[Fault, ...] = ()  # [[faults]] and the followers' join (swarm.faults), by start step
    on_agent_loss: str = "stop"  # an unplanned loss of an agent: "stop" the run or "continue" without it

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
        their content, not their path (:func:`swarm.scenario_paths.portable`).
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


def with_overrides(table: Mapping[str, Any], *, run: Mapping[str, Any] | None = None, controller: str | None = None,
                   network: Mapping[str, Any] | None = None) -> dict[str, Any]:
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


# --- parsing helpers ---------------------------------------------------------------------------


class _Ctx:
    """Carries the file name so that every error names it."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, where: str, problem: str, value: Any = None) -> ScenarioError:
        got = f" (got {value!r})" if value is not None else ""
        return ScenarioError(f"{self.source}: {where}: {problem}{got}")

    def table(self, data: Mapping[str, Any], key: str, where: str, required: bool = True) -> dict[str, Any]:
        if key not in data:
            if required:
                raise self.fail(f"{where}{key}", "missing table")
            return {}
        value = data[key]
        if not isinstance(value, Mapping):
            raise self.fail(f"{where}{key}", "must be a table", value)
        return dict(value)

    def number(self, data: Mapping[str, Any], key: str, where: str, default: float | None = None,
               positive: bool = False, non_negative: bool = False) -> float:
        if key not in data:
            if default is None:
                raise self.fail(f"{where}{key}", "missing field")
            return default
        return self.as_number(data[key], f"{where}{key}", positive=positive, non_negative=non_negative)

    def as_number(self, value: Any, where: str, positive: bool = False, non_negative: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(where, "must be a number", value)
        value = float(value)
        if not math.isfinite(value):
            raise self.fail(where, "must be finite", value)
        if positive and value <= 0:
            raise self.fail(where, "must be > 0", value)
        if non_negative and value < 0:
            raise self.fail(where, "must be >= 0", value)
        return value

    def vector(self, value: Any, where: str, length: int | None = None) -> tuple[float, ...]:
        if not isinstance(value, list):
            raise self.fail(where, "must be a list of numbers", value)
        if length is not None and len(value) != length:
            raise self.fail(where, f"must have {length} entries, has {len(value)}", value)
        return tuple(self.as_number(v, f"{where}[{n}]") for n, v in enumerate(value))

    def matrix(self, value: Any, where: str) -> np.ndarray:
        if not isinstance(value, list) or not all(isinstance(r, list) for r in value):
            raise self.fail(where, "must be a list of rows", value)
        rows = [self.vector(r, f"{where}[{n}]") for n, r in enumerate(value)]
        widths = {len(r) for r in rows}
        if len(widths) > 1:
            raise self.fail(where, f"rows have different lengths {sorted(widths)}")
        return np.array(rows, dtype=float)

    def string(self, data: Mapping[str, Any], key: str, where: str, default: str | None = None) -> str:
        if key not in data:
            if default is None:
                raise self.fail(f"{where}{key}", "missing field")
            return default
        value = data[key]
        if not isinstance(value, str):
            raise self.fail(f"{where}{key}", "must be a string", value)
        return value

    def integer(self, data: Mapping[str, Any], key: str, where: str, default: int | None = None) -> int:
        if key not in data:
            if default is None:
                raise self.fail(f"{where}{key}", "missing field")
            return default
        value = data[key]
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(f"{where}{key}", "must be an integer", value)
        return int(value)

    def signal(self, value: Any, where: str) -> Signal:
        """A number, or a table ``{bias, sin = [{amp, omega, phase}], steps = [[t, value]]}``."""
        if isinstance(value, int | float) and not isinstance(value, bool):
            return Signal(bias=self.as_number(value, where))
        if not isinstance(value, Mapping):
            raise self.fail(where, "must be a number or a table {bias, sin, steps}", value)
        unknown = set(value) - {"bias", "sin", "steps"}
        if unknown:
            raise self.fail(where, f"unknown keys {sorted(unknown)}; allowed: bias, sin, steps")
        sines = []
        for n, term in enumerate(value.get("sin", [])):
            w = f"{where}.sin[{n}]"
            if not isinstance(term, Mapping):
                raise self.fail(w, "must be a table {amp, omega, phase}", term)
            sines.append(Sine(self.number(term, "amp", w + "."), self.number(term, "omega", w + "."),
                              self.number(term, "phase", w + ".", default=0.0)))
        steps = []
        for n, pair in enumerate(value.get("steps", [])):
            t, v = self.vector(pair, f"{where}.steps[{n}]", length=2)
            steps.append((t, v))
        return Signal(self.number(value, "bias", where + ".", default=0.0), tuple(sines), tuple(sorted(steps)))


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


# --- sections ----------------------------------------------------------------------------------


def _plants(ctx: _Ctx, data: Mapping[str, Any]) -> dict[str, PlantSpec]:
    plants = dict(BUILTIN_PLANTS)
    for name, spec in ctx.table(data, "plants", "", required=False).items():
        w = f"plants.{name}."
        if not isinstance(spec, Mapping):
            raise ctx.fail(f"plants.{name}", "must be a table", spec)

        def names(key: str, spec: Mapping[str, Any] = spec, w: str = w) -> tuple[str, ...]:
            value = spec.get(key, [])
            if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
                raise ctx.fail(f"{w}{key}", "must be a list of variable names", value)
            return tuple(value)

        model = ctx.string(spec, "model", w, default="integrator")
        if model not in ("wmr", "integrator"):
            raise ctx.fail(f"{w}model", "must be 'wmr' or 'integrator'", model)
        params = {k: ctx.as_number(v, f"{w}parameters.{k}") for k, v in ctx.table(spec, "parameters", w, False).items()}
        validate = spec.get("validate", True)
        if not isinstance(validate, bool):
            raise ctx.fail(f"{w}validate", "must be true or false", validate)
        plant = PlantSpec(name, ctx.string(spec, "fmu", w), model, names("control_inputs"), names("disturbance_inputs"),
                          names("outputs"), names("initial_parameters"), params, validate)
        if model == "wmr" and (len(plant.outputs) != 4 or len(plant.control_inputs) != 2):
            raise ctx.fail(f"plants.{name}", "model 'wmr' needs 4 outputs (px, py, v, phi in that order) and 2 "
                           f"control_inputs (ua, uw), has {len(plant.outputs)} and {len(plant.control_inputs)}")
        if len(plant.initial_parameters) != len(plant.outputs):
            raise ctx.fail(f"{w}initial_parameters", f"must name one parameter per output ({len(plant.outputs)}), "
                           f"has {len(plant.initial_parameters)}", list(plant.initial_parameters))
        plants[name] = plant
    return plants


def _agent(ctx: _Ctx, spec: Any, where: str, agent_id: int, plants: Mapping[str, PlantSpec],
           default_plant: str) -> AgentSpec:
    if not isinstance(spec, Mapping):
        raise ctx.fail(where, "must be a table", spec)
    w = where + "."
    plant_name = ctx.string(spec, "plant", w, default=default_plant)
    if plant_name not in plants:
        raise ctx.fail(f"{w}plant", f"unknown plant; known: {', '.join(sorted(plants))}", plant_name)
    plant = plants[plant_name]
    n_out = len(plant.outputs)
    if "initial" not in spec:
        raise ctx.fail(f"{w}initial", "missing field")
    initial = ctx.vector(spec["initial"], f"{w}initial", length=n_out)
    n_z = consensus_size(plant)
    offset = ctx.vector(spec.get("offset", [0.0] * n_z), f"{w}offset", length=n_z)
    dist_raw = spec.get("disturbance", [])
    if not isinstance(dist_raw, list):
        raise ctx.fail(f"{w}disturbance", "must be a list of signals, one per disturbance input", dist_raw)
    if dist_raw and len(dist_raw) != len(plant.disturbance_inputs):
        raise ctx.fail(f"{w}disturbance", f"must have {len(plant.disturbance_inputs)} signals "
                       f"({', '.join(plant.disturbance_inputs)}), has {len(dist_raw)}")
    disturbance = tuple(ctx.signal(s, f"{w}disturbance[{n}]") for n, s in enumerate(dist_raw)) or tuple(
        ZERO for _ in plant.disturbance_inputs)
    inputs_raw = spec.get("inputs", [])
    if not isinstance(inputs_raw, list):
        raise ctx.fail(f"{w}inputs", "must be a list of signals, one per control input", inputs_raw)
    if inputs_raw and len(inputs_raw) != len(plant.control_inputs):
        raise ctx.fail(f"{w}inputs", f"must have {len(plant.control_inputs)} signals "
                       f"({', '.join(plant.control_inputs)}), has {len(inputs_raw)}")
    inputs = tuple(ctx.signal(s, f"{w}inputs[{n}]") for n, s in enumerate(inputs_raw)) or tuple(
        ZERO for _ in plant.control_inputs)
    return AgentSpec(agent_id, plant, initial, offset, disturbance, inputs)


def _graphs(ctx: _Ctx, data: Mapping[str, Any], n_followers: int) -> tuple[Graph, ...]:
    raw = data.get("graphs")
    if raw is None:
        raise ctx.fail("graphs", "missing: give [[graphs]] tables or a generated topology")
    if isinstance(raw, Mapping) and "generate" in raw:
        kind = ctx.string(raw, "generate", "graphs.")
        try:
            found = graphs_mod.generated_set(kind, n_followers, ctx.integer(raw, "seed", "graphs.", default=0))
        except GraphError as exc:
            raise ctx.fail("graphs.generate", str(exc), kind) from None
        return tuple(found)
    if not isinstance(raw, list) or not raw:
        raise ctx.fail("graphs", "must be a non-empty array of tables [[graphs]]", raw)
    out = []
    for n, g in enumerate(raw):
        w = f"graphs[{n}]"
        if not isinstance(g, Mapping):
            raise ctx.fail(w, "must be a table", g)
        name = ctx.string(g, "name", w + ".", default=f"G{n + 1}")
        try:
            if "L1" in g:
                l1 = ctx.matrix(g["L1"], f"{w}.L1")
                if l1.shape[0] != l1.shape[1]:
                    raise ctx.fail(f"{w}.L1", f"Laplacian block must be square, got {l1.shape[0]}x{l1.shape[1]}")
                if "L2" not in g:
                    raise ctx.fail(f"{w}.L2", "missing field (the leader column of eq. 1)")
                graph = graphs_mod.from_laplacian_blocks(name, l1, np.array(ctx.vector(g["L2"], f"{w}.L2")))
            elif "edges" in g:
                edges = []
                for e_n, e in enumerate(g["edges"]):
                    ew = f"{w}.edges[{e_n}]"
                    if not isinstance(e, list) or len(e) not in (2, 3):
                        raise ctx.fail(ew, "must be [i, j] or [i, j, weight] (i receives from j)", e)
                    i, j = (int(ctx.as_number(v, ew)) for v in e[:2])
                    weight = ctx.as_number(e[2], ew, positive=True) if len(e) == 3 else 1.0
                    edges.append((i, j, weight))
                undirected = g.get("undirected", True)
                if not isinstance(undirected, bool):
                    raise ctx.fail(f"{w}.undirected", "must be true or false", undirected)
                graph = graphs_mod.from_edges(name, n_followers, edges, undirected)
            else:
                raise ctx.fail(w, "needs either edges = [[i, j, w], ...] or L1 and L2 (eq. 1)")
        except GraphError as exc:
            raise ctx.fail(w, str(exc)) from None
        if graph.n_agents != n_followers + 1:
            raise ctx.fail(w, f"graph {name} has {graph.n_agents - 1} followers, the scenario has {n_followers}")
        out.append(graph)
    return tuple(out)


def _check_assumption_6(ctx: _Ctx, graphs: tuple[Graph, ...]) -> None:
    for n, g in enumerate(graphs):
        missing = g.unreached_followers()
        if missing:
            raise ctx.fail(f"graphs[{n}]", f"graph {g.name} has no spanning tree rooted at the leader "
                           f"(Assumption 6): followers {missing} are unreachable from agent 0")


def _schedule(ctx: _Ctx, data: Mapping[str, Any], graphs: tuple[Graph, ...], h: float, duration: float) -> Schedule:
    spec = ctx.table(data, "schedule", "", required=False) or {"period": duration, "order": [1]}
    names = {g.name: n for n, g in enumerate(graphs)}

    def index(ref: Any, where: str) -> int:
        if isinstance(ref, str):
            if ref not in names:
                raise ctx.fail(where, f"unknown graph; known: {', '.join(names)}", ref)
            return names[ref]
        if isinstance(ref, int) and not isinstance(ref, bool) and 1 <= ref <= len(graphs):
            return ref - 1
        raise ctx.fail(where, f"must be a graph name or a 1-based index 1..{len(graphs)}", ref)

    try:
        if "times" in spec:
            times = spec["times"]
            if not isinstance(times, list):
                raise ctx.fail("schedule.times", "must be a list of [t, graph]", times)
            pairs = []
            for n, p in enumerate(times):
                if not isinstance(p, list) or len(p) != 2:
                    raise ctx.fail(f"schedule.times[{n}]", "must be [t, graph]", p)
                pairs.append((ctx.as_number(p[0], f"schedule.times[{n}][0]", non_negative=True),
                              index(p[1], f"schedule.times[{n}][1]")))
            return schedule_mod.explicit(pairs, h)
        order = spec.get("order", list(range(1, len(graphs) + 1)))
        if not isinstance(order, list):
            raise ctx.fail("schedule.order", "must be a list of graphs", order)
        period = ctx.number(spec, "period", "schedule.", positive=True)
        return schedule_mod.periodic(period, [index(r, f"schedule.order[{n}]") for n, r in enumerate(order)],
                                     h, duration)
    except ScheduleError as exc:
        raise ctx.fail("schedule", str(exc)) from None


def _link_params(ctx: _Ctx, spec: Mapping[str, Any], where: str, base: LinkParams) -> LinkParams:
    burst = base.burst
    if "burst" in spec:
        b = ctx.table(spec, "burst", where)
        bw = f"{where}burst."
        burst = Burst(ctx.number(b, "p_gb", bw), ctx.number(b, "p_bg", bw),
                      ctx.number(b, "loss_good", bw, default=0.0), ctx.number(b, "loss_bad", bw, default=1.0))
    params = LinkParams(
        delay=ctx.number(spec, "delay", where, default=base.delay),
        jitter=ctx.number(spec, "jitter", where, default=base.jitter),
        loss=ctx.number(spec, "loss", where, default=base.loss),
        burst=burst,
    )
    try:
        params.validate(where.rstrip("."))
    except ImpairmentError as exc:
        raise ctx.fail(where.rstrip("."), str(exc)) from None
    return params


def _links(ctx: _Ctx, spec: Mapping[str, Any], where: str, n_agents: int,
           default: LinkParams) -> dict[tuple[int, int], LinkParams]:
    out = {}
    for n, link in enumerate(spec.get("links", [])):
        w = f"{where}links[{n}]."
        if not isinstance(link, Mapping):
            raise ctx.fail(w.rstrip("."), "must be a table {from, to, delay, ...}", link)
        src, dst = ctx.integer(link, "from", w), ctx.integer(link, "to", w)
        for key, idx in (("from", src), ("to", dst)):
            if not 0 <= idx < n_agents:
                raise ctx.fail(f"{w}{key}", f"agent must be in 0..{n_agents - 1}", idx)
        out[(src, dst)] = _link_params(ctx, link, w, default)
    return out


def _network(ctx: _Ctx, data: Mapping[str, Any], n_agents: int, h: float) -> NetworkSpec:
    spec = ctx.table(data, "network", "", required=False)
    default = _link_params(ctx, spec, "network.", LinkParams())
    links = _links(ctx, spec, "network.", n_agents, default)
    changes = []
    for n, ch in enumerate(spec.get("changes", [])):
        w = f"network.changes[{n}]."
        at = ctx.number(ch, "at", w, non_negative=True)
        try:
            step = schedule_mod.to_step(at, h, f"{w}at")
        except ScheduleError as exc:
            raise ctx.fail(f"{w}at", str(exc)) from None
        keys = set(ch) - {"at", "links"}
        new_default = _link_params(ctx, ch, w, default) if keys else None
        changes.append(NetworkChange(step, new_default, _links(ctx, ch, w, n_agents, new_default or default)))
    changes.sort(key=lambda c: c.step)
    return NetworkSpec(default, links, ctx.number(spec, "self_delay", "network.", default=0.0, non_negative=True),
                       tuple(changes))


RADIO_NUMBERS = {
    # key: (must be > 0, may be 0)
    "range": (True, False), "hysteresis": (False, True), "update": (True, False), "loss_max": (False, True),
    "edge": (True, False), "softness": (True, False), "tx_power": (False, False), "pl0": (False, False),
    "d0": (True, False), "exponent": (True, False), "noise_floor": (False, False), "snr50": (False, False),
    "snr_width": (True, False), "delay_per_m": (False, True),
}


def _radio(ctx: _Ctx, data: Mapping[str, Any], h: float) -> RadioSpec | None:
    """``[network.radio]`` (see :mod:`swarm.radio`), or None."""
    spec = ctx.table(ctx.table(data, "network", "", required=False), "radio", "network.", required=False)
    if not spec:
        return None
    w = "network.radio."
    unknown = sorted(set(spec) - set(RADIO_NUMBERS) - {"model"})
    if unknown:
        raise ctx.fail(w + unknown[0], f"unknown key; known: {', '.join(sorted([*RADIO_NUMBERS, 'model']))}")
    if "range" not in spec:
        raise ctx.fail(w + "range", "missing field (the communication range [m])")
    model = ctx.string(spec, "model", w, default="soft-edge")
    if model not in RADIO_MODELS:
        raise ctx.fail(w + "model", f"must be one of {', '.join(RADIO_MODELS)}", model)
    values = {key: ctx.as_number(spec[key], w + key, positive=pos, non_negative=nonneg)
              for key, (pos, nonneg) in RADIO_NUMBERS.items() if key in spec}
    if not values.get("loss_max", 1.0) <= 1.0:
        raise ctx.fail(w + "loss_max", "must be a probability in [0, 1]", values["loss_max"])
    radio = RadioSpec(model=model, **values)
    try:
        schedule_mod.to_step(radio.update, h, w + "update")
    except ScheduleError as exc:
        raise ctx.fail(w + "update", str(exc)) from None
    return radio


def from_dict(data: Mapping[str, Any], source: str = "<scenario>", *, load_controller: bool = True) -> Scenario:
    """Validate a parsed scenario table (variants already applied).

    File paths still relative here (the scenario's own were anchored to its folder by :func:`load`)
    are taken relative to the working directory; the scenario's ``raw`` table holds them absolute.
    ``load_controller=False`` takes ``controller.kind`` as it is, without loading (or checking) the class:
    for looking at a recorded run, whose controller file may be gone.
    """
    ctx = _Ctx(source)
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
    clock = ctx.string(run, "clock", "run.", default="lockstep")
    if clock not in ("lockstep", "realtime"):
        raise ctx.fail("run.clock", "must be 'lockstep' or 'realtime'", clock)
    rtf = ctx.number(run, "rtf", "run.", default=1.0, positive=True)
    on_agent_loss = faults_mod.loss_policy(run.get("on_agent_loss", "stop"), ctx.fail)

    plants = _plants(ctx, data)
    leader = _agent(ctx, ctx.table(data, "leader", ""), "leader", 0, plants, "wmr")
    followers_raw = data.get("followers")
    if not isinstance(followers_raw, list) or not followers_raw:
        raise ctx.fail("followers", "must be a non-empty array of tables [[followers]]", followers_raw)
    followers = tuple(_agent(ctx, f, f"followers[{n}]", n + 1, plants, "wmr") for n, f in enumerate(followers_raw))
    agents = (leader, *followers)
    if "join" in data["leader"]:
        raise ctx.fail("leader.join", "the leader cannot join late (it is the root of every graph)",
                       data["leader"]["join"])
    joins = {n + 1: f["join"] for n, f in enumerate(followers_raw) if "join" in f}
    faults = faults_mod.parse(data.get("faults"), joins, len(agents), h, int(round(duration / h)), ctx.fail)
    sizes = {a.id: consensus_size(a.plant) for a in agents}
    if len(set(sizes.values())) > 1:
        raise ctx.fail("followers", f"all agents must share the consensus-state size, got {sizes} (agent: size)")

    radio = _radio(ctx, data, h)
    if radio is None:
        graph_set = _graphs(ctx, data, len(followers))
        _check_assumption_6(ctx, graph_set)
        schedule = _schedule(ctx, data, graph_set, h, duration)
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
        digest = scenario_paths.file_digest(ref.source) if ref.source is not None else None

    network = _network(ctx, data, len(agents), h)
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
        clock=clock,
        rtf=rtf,
        raw=copy.deepcopy(dict(data)),
        radio=radio,
        faults=faults,
        on_agent_loss=on_agent_loss,
    )


def load(path: str | Path, variants: list[str] | None = None) -> Scenario:
    """Read, merge the selected variants into, and validate a scenario file."""
    path = Path(path)
    source = path.name
    try:
        text = path.read_text()
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read scenario file: {exc.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: not valid TOML: {exc}") from None
    table = scenario_paths.anchor(apply_variants(data, variants or [], source), path.resolve().parent)
    scenario = from_dict(table, source)
    return replace(scenario, source=str(path))
