"""Choosing the scenario of a run: a topology or a file, variants, ``--set`` settings and overrides.

:class:`ScenarioChoice` holds what a command line (or a caller of the API) chose; :func:`resolve`
turns it into a validated :class:`~swarm.scenario.Scenario`. The choice's fields are named after the
command-line flags (``h`` is ``--h``, ``self_delay`` is ``--self-delay``), so an error names the flag.

- ``--topology paper`` (default) is ``scenarios/paper.toml``: three followers, so ``--agents``
  must be 3 or absent;
- ``--topology line|ring|star|random --agents N`` generates N followers from the paper's template
  (:mod:`swarm.scenario.generate`);
- ``--scenario FILE`` reads any scenario file (``--topology`` and ``--agents`` then do not apply).

Settings (``--set controller.alpha=3``, :mod:`swarm.scenario.overrides`) are applied to the table
first, then the overrides (``--h``, ``--duration``, ``--seed``, ``--controller``, ``--delay``, ...),
and the result is validated again, so an override gets the same clear errors as a file, named by
the flag that caused it. ``write_resolved`` saves the final table as TOML for the agent
processes, which therefore run exactly what the orchestrator validated.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import partial
from importlib import resources
from pathlib import Path
from typing import Any

import tomli_w

from swarm.scenario import model as scenario_mod
from swarm.scenario import overrides
from swarm.scenario import paths as scenario_paths
from swarm.scenario.generate import generated
from swarm.scenario.model import Scenario, ScenarioError

_DURATION = re.compile(r"^\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*(s|ms|us|µs)?\s*$")


def scenario_dir() -> Path:
    return Path(str(resources.files("scenarios")))


def paper_path() -> Path:
    return scenario_dir() / "paper.toml"


def parse_seconds(text: str | float, what: str) -> float:
    """``"20ms"``, ``"0.02"``, ``"0.02s"`` -> seconds."""
    m = _DURATION.match(str(text))
    if not m and _DURATION.match(str(text).strip().removeprefix("-")):
        raise ScenarioError(f"{what} {text}: must be >= 0 (a time cannot be negative)")
    if not m:
        raise ScenarioError(f"{what}: {text!r} is not a time like 20ms, 0.02s or 0.02")
    scale = {"s": 1.0, None: 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6}[m.group(2)]
    return float(m.group(1)) * scale


def parse_fraction(text: str | float, what: str) -> float:
    """``"0.1"`` or ``"10%"`` -> 0.1."""
    s = str(text).strip()
    try:
        return float(s[:-1]) / 100.0 if s.endswith("%") else float(s)
    except ValueError:
        raise ScenarioError(f"{what}: {text!r} is not a probability like 0.1 or 10%") from None


@dataclass(frozen=True)
class ScenarioChoice:
    """What a run's scenario is: a built-in topology or a file, with variants, settings and overrides.

    ``None`` means "as the scenario says". Times may be numbers (seconds) or text like ``"20ms"``,
    probabilities numbers or text like ``"10%"``; ``settings`` are ``(key path, value)`` pairs or
    ``"key=value"`` texts (values typed as TOML reads them).
    """

    topology: str | None = None
    agents: int | None = None
    scenario: str | Path | None = None
    variant: Sequence[str] = ()
    settings: Sequence[tuple[str, Any] | str] = ()
    duration: float | None = None
    h: float | None = None
    seed: int | None = None
    controller: str | None = None
    clock: str | None = None
    rtf: float | None = None
    delay: str | float | None = None
    jitter: str | float | None = None
    loss: str | float | None = None
    burst: str | None = None
    self_delay: str | float | None = None
    link: Sequence[str] = field(default_factory=tuple)

    def setting_pairs(self) -> list[tuple[str, Any]]:
        return [overrides.parse_setting(s) if isinstance(s, str) else (s[0], s[1]) for s in self.settings]


def network_overrides(choice: ScenarioChoice) -> dict[str, Any]:
    """The ``[network]`` overrides of a choice, in seconds and probabilities."""
    out: dict[str, Any] = {}
    if choice.delay is not None:
        out["delay"] = parse_seconds(choice.delay, "--delay")
    if choice.jitter is not None:
        out["jitter"] = parse_seconds(choice.jitter, "--jitter")
    if choice.loss is not None:
        out["loss"] = parse_fraction(choice.loss, "--loss")
    if choice.self_delay is not None:
        out["self_delay"] = parse_seconds(choice.self_delay, "--self-delay")
    if choice.burst is not None:
        try:
            p_gb, p_bg = (float(v) for v in choice.burst.split(","))
        except ValueError:
            raise ScenarioError(f"--burst: {choice.burst!r} must be P_GB,P_BG, e.g. 0.01,0.2") from None
        out["burst"] = {"p_gb": p_gb, "p_bg": p_bg}
    links = []
    for text in choice.link:
        parts = text.split(":")
        if len(parts) not in (3, 4) or not all(p.strip().isdigit() for p in parts[:2]):
            raise ScenarioError(f"--link: {text!r} must be SRC:DST:DELAY[:LOSS], e.g. 0:1:50ms:0.2")
        link: dict[str, Any] = {
            "from": int(parts[0]),
            "to": int(parts[1]),
            "delay": parse_seconds(parts[2], "--link delay"),
        }
        if len(parts) == 4:
            link["loss"] = parse_fraction(parts[3], "--link loss")
        links.append(link)
    if links:
        out["links"] = links
    return out


def base_table(choice: ScenarioChoice) -> tuple[dict[str, Any], str]:
    """The scenario table (variants applied) and its source name, before overrides."""
    topology = choice.topology or "paper"
    if choice.scenario:
        path = Path(choice.scenario)
        source = str(path)
        data = scenario_mod.read_scenario_table(path)
        if choice.agents is not None and choice.agents != len(data.get("followers", [])):
            raise ScenarioError(f"--agents {choice.agents}: {path.name} has {len(data.get('followers', []))} followers")
        # the file's own relative paths (controller file, plant FMUs) are relative to its folder
        return scenario_paths.anchor(
            scenario_mod.apply_variants(data, list(choice.variant), path.name), path.resolve().parent
        ), source
    paper = scenario_mod.read_table(paper_path())
    if topology == "paper":
        if choice.agents is not None and choice.agents != 3:
            raise ScenarioError(
                f"--agents {choice.agents}: the paper topology has exactly 3 followers; "
                "use --topology line|ring|star|random for other sizes"
            )
        return scenario_mod.apply_variants(paper, list(choice.variant), "paper.toml"), str(paper_path())
    n = choice.agents if choice.agents is not None else 3
    table = scenario_mod.apply_variants(
        paper, [v for v in choice.variant if v not in ("formation", "pt30")], "paper.toml"
    )
    try:
        data = generated(table, topology, n, seed=int(choice.seed or table["run"].get("seed", 0)))
    except ValueError as exc:
        raise ScenarioError(f"--topology: {exc}") from None
    return data, f"{topology}-{n}"


# The flag behind each key of network_overrides(), for error messages.
_NETWORK_FLAGS = {
    "delay": "delay",
    "jitter": "jitter",
    "loss": "loss",
    "self_delay": "self_delay",
    "burst": "burst",
    "links": "link",
}


def resolve(choice: ScenarioChoice) -> Scenario:
    """The validated scenario of a choice; a setting or override that makes it invalid is named by
    its flag (``--h 0: must be > 0``, ``--set controller.alpha=-1: ...``), not by the file it was applied to."""
    data, source = base_table(choice)
    run = {key: getattr(choice, key) for key in ("h", "duration", "seed", "clock", "rtf")}
    network = network_overrides(choice)
    flags = _flags(choice, run, network)
    table = data
    for _, change in flags:
        table = change(table)
    try:
        return scenario_mod.from_dict(table, source)
    except ScenarioError as exc:
        raise _blame_flags(exc, data, source, flags) from None


Change = Callable[[Mapping[str, Any]], dict[str, Any]]


def _flags(choice: ScenarioChoice, run: dict[str, Any], network: dict[str, Any]) -> list[tuple[str, Change]]:
    """Each setting and override given, in the order applied: (``--flag value`` as typed, the change)."""
    out: list[tuple[str, Change]] = []
    for key, value in choice.setting_pairs():
        text = value if isinstance(value, str) else tomli_w.dumps({"v": _tomlable(value)}).strip()[4:]
        out.append((f"--set {key}={text}", partial(overrides.apply_settings, settings=[(key, value)])))
    for key, value in run.items():
        if value is not None:
            typed = f"--{key} {value:g}" if isinstance(value, float) else f"--{key} {value}"
            out.append((typed, partial(scenario_mod.with_overrides, run={key: value})))
    if choice.controller is not None:
        out.append(
            (
                f"--controller {choice.controller}",
                lambda t: scenario_mod.with_overrides(t, controller=choice.controller),
            )
        )
    for key, value in network.items():
        flag = _NETWORK_FLAGS[key]
        typed = getattr(choice, flag)
        shown = " ".join(typed) if isinstance(typed, list | tuple) else typed
        out.append((f"--{flag.replace('_', '-')} {shown}", partial(scenario_mod.with_overrides, network={key: value})))
    return out


def _blame_flags(
    exc: ScenarioError, data: dict[str, Any], source: str, flags: list[tuple[str, Change]]
) -> ScenarioError:
    """The error of ``exc`` named by the setting or override flag(s) that cause it (the file's own error as is)."""
    if not flags:
        return exc
    try:
        scenario_mod.from_dict(data, source)
    except ScenarioError:
        return exc  # the scenario is invalid without any override
    for typed, change in flags:
        try:
            scenario_mod.from_dict(change(data), source)
        except ScenarioError as one:
            problem = str(one).removeprefix(f"{source}: ").split(": ", 1)[-1]  # drop "file: field: "
            return ScenarioError(f"{typed}: {problem}")
    together = ", ".join(typed for typed, _ in flags)
    return ScenarioError(f"{together} together: {str(exc).removeprefix(f'{source}: ')}")


def write_resolved(scenario: Scenario, path: Path) -> Path:
    """Save the scenario's final table as TOML (what the agent processes will load)."""
    table = {k: v for k, v in scenario.raw.items() if k not in ("variants", "selected_variants")}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(tomli_w.dumps(_tomlable(table)))
    return path


def _tomlable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _tomlable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_tomlable(v) for v in value]
    return value
