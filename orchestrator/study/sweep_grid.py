"""The grid of a sweep: axes from the command line, and one task per run.

Axes: ``--delay``, ``--jitter`` (times) and ``--loss`` (probabilities) take comma-separated values
and ``START:STOP:STEP`` ranges (``STOP`` included), mixed freely: ``0:50ms:5ms``, ``0,0.05,0.1``,
``0:20ms:10ms,50ms``. ``--range`` (metres, e.g. ``2:4:0.5`` or ``2.5,3.2m``) sweeps
``network.radio.range`` of a scenario with radio links (``[network.radio]``; any other scenario
is refused, naming the flag). ``--controller`` takes a comma list. An axis not given keeps the
scenario's own value. ``--seeds N`` runs the seeds ``S, S+1, ..., S+N-1`` of the scenario's ``run.seed`` ``S``
(or ``--seed S``); the seed drives the loss and jitter draws only, so a grid point with no random
impairment (no loss, jitter or burst on any link) is run once, with seed ``S``: every other seed
would give the same bits.

The scenario of a task is the base scenario of its controller (for ``pt30`` with the scenario's
``pt30`` variant applied when it has one: double-integrator followers, as in the paper's Figs.
8-10) with ``network.delay``, ``jitter``, ``loss``, ``network.radio.range`` (radio scenarios) and
``run.seed`` set, and with
``network.self_delay = delay`` when the delay is *uniform* (``--uniform-delay``, or the
scenario's ``[study] uniform_delay``).
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from orchestrator.launch import scenario_choice
from orchestrator.launch.scenario_choice import ScenarioChoice
from swarm.analysis import metrics
from swarm.network.impairments import LinkParams
from swarm.scenario.model import Scenario, ScenarioError


@dataclass(frozen=True)
class Point:
    """One grid point (times in seconds) and seed."""

    controller: str
    delay: float
    jitter: float
    loss: float
    seed: int
    range: float | None = None  # network.radio.range (m); None: the scenario has no radio links

    @property
    def key(self) -> tuple[str, str, str, str, str, str]:
        """Identity of the run in the CSV (values as written there)."""
        return (
            self.controller,
            fmt_ms(self.delay),
            fmt_ms(self.jitter),
            fmt_float(self.loss),
            str(self.seed),
            fmt_range(self.range),
        )

    @property
    def group(self) -> tuple[str, float, float, float | None]:
        """The curve / bisection group: controller, loss, jitter, radio range."""
        return (self.controller, self.loss, self.jitter, self.range)


@dataclass(frozen=True)
class Task:
    """Everything a worker process needs for one run (picklable)."""

    point: Point
    table: dict[str, Any]  # the scenario table with the point's overrides applied
    source: str
    study: str = "grid"  # "grid" or "critical"
    band: float = metrics.DEFAULT_BANDS["position"]  # of the consensus criterion and the settling time (m)


def fmt_ms(seconds: float) -> str:
    """Seconds as milliseconds in the CSV: ``0.02`` -> ``"20"``."""
    return fmt_float(seconds * 1e3)


def fmt_float(x: float) -> str:
    return f"{round(x, 9):.9g}"


def fmt_range(metres: float | None) -> str:
    """The radio range in the CSV (metres); empty for a scenario without radio links."""
    return "" if metres is None else fmt_float(metres)


def _range(text: str, parse: Callable[[str], float]) -> list[float]:
    start, stop, step = (parse(p) for p in text.split(":"))
    if step <= 0:
        raise ScenarioError(f"{text!r}: the step must be > 0")
    if stop < start:
        raise ScenarioError(f"{text!r}: STOP is smaller than START")
    n = int(math.floor((stop - start) / step + 1e-9))
    return [round(start + k * step, 12) for k in range(n + 1)]


def parse_axis(text: str, parse: Callable[[str], float], what: str) -> list[float]:
    """Values of ``--delay``/``--jitter``/``--loss``: comma list of values and START:STOP:STEP ranges."""
    out: list[float] = []
    for part in filter(None, (p.strip() for p in text.split(","))):
        if ":" in part:
            if part.count(":") != 2:
                raise ScenarioError(f"{what}: {part!r} must be START:STOP:STEP, e.g. 0:50ms:5ms")
            out.extend(_range(part, parse))
        else:
            out.append(parse(part))
    if not out:
        raise ScenarioError(f"{what}: no values in {text!r}")
    if any(v < 0 for v in out):
        raise ScenarioError(f"{what}: values must be >= 0 (got {text!r})")
    return sorted(set(out))


def delays(text: str) -> list[float]:
    return parse_axis(text, lambda s: scenario_choice.parse_seconds(s, "--delay"), "--delay")


def jitters(text: str) -> list[float]:
    return parse_axis(text, lambda s: scenario_choice.parse_seconds(s, "--jitter"), "--jitter")


def losses(text: str) -> list[float]:
    vals = parse_axis(text, lambda s: scenario_choice.parse_fraction(s, "--loss"), "--loss")
    if any(v > 1 for v in vals):
        raise ScenarioError(f"--loss: probabilities must be <= 1 (got {text!r})")
    return vals


def parse_metres(text: str, flag: str) -> float:
    """A distance in metres: ``3``, ``3.2``, ``3.2m``."""
    value = text.strip().lower().removesuffix("m").strip()
    try:
        return float(value)
    except ValueError:
        raise ScenarioError(f"{flag}: {text!r} is not a distance in metres (e.g. 3.2 or 3.2m)") from None


def ranges(text: str) -> list[float]:
    """Values of ``--range`` (metres, > 0)."""
    vals = parse_axis(text, lambda s: parse_metres(s, "--range"), "--range")
    if any(v <= 0 for v in vals):
        raise ScenarioError(f"--range: a radio range must be > 0 m (got {text!r})")
    return vals


def radio_range(scenario: Scenario, swept: bool) -> float | None:
    """The scenario's own radio range; ``swept`` (``--range`` given) on a scenario without radio
    links is an error naming the flag."""
    if scenario.radio is None:
        if swept:
            raise ScenarioError(
                f"--range: {scenario.source} has no [network.radio] (radio links) whose range "
                "could be swept; use a radio scenario, e.g. --scenario scenarios/radio.toml"
            )
        return None
    return scenario.radio.range


def controllers(text: str) -> list[str]:
    out = [c.strip() for c in text.split(",") if c.strip()]
    if not out:
        raise ScenarioError(f"--controller: no controller in {text!r}")
    return list(dict.fromkeys(out))


# --- base scenarios --------------------------------------------------------------------------------


GRID_AXES = ("delay", "jitter", "loss")  # cleared in a base choice; controller is set, the first seed kept


def base_choice(choice: ScenarioChoice, controller: str | None) -> ScenarioChoice:
    """The scenario choice of one controller's base scenario: grid axes removed, pt30's variant added."""
    axes_off: dict[str, Any] = dict.fromkeys(GRID_AXES)
    out = dataclasses.replace(choice, **axes_off, controller=controller)
    if controller == "pt30" and "pt30" not in out.variant:
        table, _ = scenario_choice.base_table(out)
        if "pt30" in table.get("variants", {}):
            out = dataclasses.replace(out, variant=(*out.variant, "pt30"))
    return out


def base_scenario(choice: ScenarioChoice, controller: str | None) -> Scenario:
    return scenario_choice.resolve(base_choice(choice, controller))


def study_settings(scenario: Scenario) -> dict[str, Any]:
    """The scenario's optional ``[study]`` table (``uniform_delay``, ``criterion``, ``delays``)."""
    study = scenario.raw.get("study", {})
    if not isinstance(study, Mapping):
        raise ScenarioError(f"{scenario.source}: study: must be a table")
    unknown = set(study) - {"uniform_delay", "criterion", "delays"}
    if unknown:
        raise ScenarioError(f"{scenario.source}: study: unknown keys {sorted(unknown)}")
    return dict(study)


def point_table(base: Scenario, point: Point, uniform: bool) -> dict[str, Any]:
    """The scenario table of one run."""
    table = {k: v for k, v in copy.deepcopy(dict(base.raw)).items() if k not in ("variants", "selected_variants")}
    table.setdefault("run", {})["seed"] = point.seed
    net = dict(table.get("network", {}))
    net.update({"delay": point.delay, "jitter": point.jitter, "loss": point.loss})
    if uniform:
        net["self_delay"] = point.delay
    if point.range is not None:
        net["radio"] = {**net.get("radio", {}), "range": point.range}
    table["network"] = net
    table.setdefault("controller", {})["kind"] = point.controller
    return table


def is_random(scenario: Scenario) -> bool:
    """Whether the seed matters: some link has loss, jitter or a burst model, or radio links lose packets."""
    net = scenario.network
    params: list[LinkParams] = [net.default, *net.links.values()]
    for c in net.changes:
        params += [*(p for p in [c.default] if p is not None), *c.links.values()]
    radio = scenario.radio
    if radio is not None and (radio.model == "log-distance" or radio.loss_max > 0):
        return True  # the radio's distance-dependent losses are drawn from the seed too
    return any(p.loss > 0 or p.jitter > 0 or p.burst is not None for p in params)


def seeds_for(base_seed: int, n: int) -> list[int]:
    return [base_seed + k for k in range(max(1, n))]


def grid_points(
    ctrls: Sequence[str],
    delay_values: Iterable[float],
    jitter_values: Iterable[float],
    loss_values: Iterable[float],
    seeds: Sequence[int],
    range_values: Sequence[float | None] = (None,),
) -> list[Point]:
    """Every (controller, range, delay, jitter, loss, seed), delay innermost after the seed."""
    return [
        Point(c, d, j, ls, s, r)
        for c in ctrls
        for r in range_values
        for ls in loss_values
        for j in jitter_values
        for d in delay_values
        for s in seeds
    ]
