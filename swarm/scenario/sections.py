"""The sections of a scenario file, one parser each: plants, agents, graphs, schedule, network
(links, changes) and radio. Each reads with a :class:`swarm.scenario.tables.TableReader`, whose errors
name the file, the field and the value; :func:`swarm.scenario.model.from_dict` puts them together."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from swarm.network import graphs as graphs_mod
from swarm.network import schedule as schedule_mod
from swarm.network.graphs import Graph, GraphError
from swarm.network.impairments import Burst, ImpairmentError, LinkParams, NetworkChange, NetworkSpec
from swarm.network.radio import MODELS as RADIO_MODELS
from swarm.network.radio import RadioSpec
from swarm.network.schedule import Schedule, ScheduleError
from swarm.scenario.agent_spec import BUILTIN_PLANTS, AgentSpec, PlantSpec, consensus_size
from swarm.scenario.tables import TableReader
from swarm.signals import ZERO, Signal


def parse_plants(ctx: TableReader, data: Mapping[str, Any]) -> dict[str, PlantSpec]:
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
        plant = PlantSpec(
            name,
            ctx.string(spec, "fmu", w),
            model,
            names("control_inputs"),
            names("disturbance_inputs"),
            names("outputs"),
            names("initial_parameters"),
            params,
            validate,
        )
        if model == "wmr" and (len(plant.outputs) != 4 or len(plant.control_inputs) != 2):
            raise ctx.fail(
                f"plants.{name}",
                "model 'wmr' needs 4 outputs (px, py, v, phi in that order) and 2 "
                f"control_inputs (ua, uw), has {len(plant.outputs)} and {len(plant.control_inputs)}",
            )
        if len(plant.initial_parameters) != len(plant.outputs):
            raise ctx.fail(
                f"{w}initial_parameters",
                f"must name one parameter per output ({len(plant.outputs)}), has {len(plant.initial_parameters)}",
                list(plant.initial_parameters),
            )
        plants[name] = plant
    return plants


def parse_agent(
    ctx: TableReader, spec: Any, where: str, agent_id: int, plants: Mapping[str, PlantSpec], default_plant: str
) -> AgentSpec:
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
    disturbance = _signals(ctx, spec, "disturbance", f"{w}disturbance", plant.disturbance_inputs, "disturbance")
    inputs = _signals(ctx, spec, "inputs", f"{w}inputs", plant.control_inputs, "control")
    return AgentSpec(agent_id, plant, initial, offset, disturbance, inputs)


def _signals(
    ctx: TableReader, spec: Mapping[str, Any], key: str, where: str, names: tuple[str, ...], what: str
) -> tuple[Signal, ...]:
    """One signal per plant input ``names`` from the list ``spec[key]`` (zero for every input if absent)."""
    raw = spec.get(key, [])
    if not isinstance(raw, list):
        raise ctx.fail(where, f"must be a list of signals, one per {what} input", raw)
    if raw and len(raw) != len(names):
        raise ctx.fail(where, f"must have {len(names)} signals ({', '.join(names)}), has {len(raw)}")
    return tuple(ctx.signal(v, f"{where}[{n}]") for n, v in enumerate(raw)) or tuple(ZERO for _ in names)


def parse_graphs(ctx: TableReader, data: Mapping[str, Any], n_followers: int) -> tuple[Graph, ...]:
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


def check_assumption_6(ctx: TableReader, graphs: tuple[Graph, ...]) -> None:
    for n, g in enumerate(graphs):
        missing = g.unreached_followers()
        if missing:
            raise ctx.fail(
                f"graphs[{n}]",
                f"graph {g.name} has no spanning tree rooted at the leader "
                f"(Assumption 6): followers {missing} are unreachable from agent 0",
            )


def parse_schedule(
    ctx: TableReader, data: Mapping[str, Any], graphs: tuple[Graph, ...], h: float, duration: float
) -> Schedule:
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
                pairs.append(
                    (
                        ctx.as_number(p[0], f"schedule.times[{n}][0]", non_negative=True),
                        index(p[1], f"schedule.times[{n}][1]"),
                    )
                )
            return schedule_mod.explicit(pairs, h)
        order = spec.get("order", list(range(1, len(graphs) + 1)))
        if not isinstance(order, list):
            raise ctx.fail("schedule.order", "must be a list of graphs", order)
        period = ctx.number(spec, "period", "schedule.", positive=True)
        return schedule_mod.periodic(
            period, [index(r, f"schedule.order[{n}]") for n, r in enumerate(order)], h, duration
        )
    except ScheduleError as exc:
        raise ctx.fail("schedule", str(exc)) from None


def _link_params(ctx: TableReader, spec: Mapping[str, Any], where: str, base: LinkParams) -> LinkParams:
    burst = base.burst
    if "burst" in spec:
        b = ctx.table(spec, "burst", where)
        bw = f"{where}burst."
        burst = Burst(
            ctx.number(b, "p_gb", bw),
            ctx.number(b, "p_bg", bw),
            ctx.number(b, "loss_good", bw, default=0.0),
            ctx.number(b, "loss_bad", bw, default=1.0),
        )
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


def _links(
    ctx: TableReader, spec: Mapping[str, Any], where: str, n_agents: int, default: LinkParams
) -> dict[tuple[int, int], LinkParams]:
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


def parse_network(ctx: TableReader, data: Mapping[str, Any], n_agents: int, h: float) -> NetworkSpec:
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
    return NetworkSpec(
        default, links, ctx.number(spec, "self_delay", "network.", default=0.0, non_negative=True), tuple(changes)
    )


RADIO_NUMBERS = {
    # key: (must be > 0, may be 0)
    "range": (True, False),
    "hysteresis": (False, True),
    "update": (True, False),
    "loss_max": (False, True),
    "edge": (True, False),
    "softness": (True, False),
    "tx_power": (False, False),
    "pl0": (False, False),
    "d0": (True, False),
    "exponent": (True, False),
    "noise_floor": (False, False),
    "snr50": (False, False),
    "snr_width": (True, False),
    "delay_per_m": (False, True),
}


def parse_radio(ctx: TableReader, data: Mapping[str, Any], h: float) -> RadioSpec | None:
    """``[network.radio]`` (see :mod:`swarm.network.radio`), or None."""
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
    values = {
        key: ctx.as_number(spec[key], w + key, positive=pos, non_negative=nonneg)
        for key, (pos, nonneg) in RADIO_NUMBERS.items()
        if key in spec
    }
    if not values.get("loss_max", 1.0) <= 1.0:
        raise ctx.fail(w + "loss_max", "must be a probability in [0, 1]", values["loss_max"])
    radio = RadioSpec(model=model, **values)
    try:
        schedule_mod.to_step(radio.update, h, w + "update")
    except ScheduleError as exc:
        raise ctx.fail(w + "update", str(exc)) from None
    return radio
