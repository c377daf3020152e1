"""Choosing the scenario of a command: ``--topology``, ``--agents``, ``--scenario``, overrides.

- ``--topology paper`` (default) is ``scenarios/paper.toml``: three followers, so ``--agents``
  must be 3 or absent;
- ``--topology line|ring|star|random --agents N`` generates N followers from the paper's template
  (:mod:`swarm.scenario.generate`);
- ``--scenario FILE`` reads any scenario file (``--topology`` and ``--agents`` then do not apply).

Command-line overrides (``--h``, ``--duration``, ``--seed``, ``--controller``, ``--delay``, ...)
are applied to the scenario table and the result is validated again, so an override gets the
same clear errors as a file. ``write_resolved`` saves the final table as TOML for the agent
processes, which therefore run exactly what the orchestrator validated.
"""

from __future__ import annotations

import argparse
import re
from importlib import resources
from pathlib import Path
from typing import Any

import tomli_w

from swarm.scenario import model as scenario_mod
from swarm.scenario import paths as scenario_paths
from swarm.scenario.generate import generated
from swarm.scenario.model import Scenario, ScenarioError

_DURATION = re.compile(r"^\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*(s|ms|us|µs)?\s*$")


def scenario_dir() -> Path:
    return Path(str(resources.files("scenarios")))


def paper_path() -> Path:
    return scenario_dir() / "paper.toml"


def parse_seconds(text: str, what: str) -> float:
    """``"20ms"``, ``"0.02"``, ``"0.02s"`` -> seconds."""
    m = _DURATION.match(str(text))
    if not m and _DURATION.match(str(text).strip().removeprefix("-")):
        raise ScenarioError(f"{what} {text}: must be >= 0 (a time cannot be negative)")
    if not m:
        raise ScenarioError(f"{what}: {text!r} is not a time like 20ms, 0.02s or 0.02")
    scale = {"s": 1.0, None: 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6}[m.group(2)]
    return float(m.group(1)) * scale


def parse_fraction(text: str, what: str) -> float:
    """``"0.1"`` or ``"10%"`` -> 0.1."""
    s = str(text).strip()
    try:
        return float(s[:-1]) / 100.0 if s.endswith("%") else float(s)
    except ValueError:
        raise ScenarioError(f"{what}: {text!r} is not a probability like 0.1 or 10%") from None


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The scenario-selection and override flags shared by up, reference, check, sweep, compose."""
    g = p.add_argument_group("scenario")
    g.add_argument("--topology", default=None, help="paper (default) or line, ring, star, random")
    g.add_argument("--agents", type=int, default=None, help="number of followers (the leader is added)")
    g.add_argument("--scenario", default=None, help="a scenario TOML file")
    g.add_argument("--variant", action="append", default=[], help="scenario variant (formation, pt30, ...)")
    g.add_argument("--duration", type=float, default=None, help="simulated seconds")
    g.add_argument("--h", type=float, default=None, help="step [s]")
    g.add_argument("--seed", type=int, default=None)
    g.add_argument(
        "--controller",
        default=None,
        help="smc, smc-sat, pt30, linear, an installed name, module:Class or path/to/file.py:Class "
        "(a relative path: to the working directory)",
    )
    n = p.add_argument_group("impairments (emulated, per directed link)")
    n.add_argument("--delay", default=None, help="constant delay on every link, e.g. 20ms")
    n.add_argument("--jitter", default=None, help="uniform extra delay 0..J, e.g. 5ms")
    n.add_argument("--loss", default=None, help="Bernoulli loss probability, e.g. 0.1 or 10%%")
    n.add_argument(
        "--burst",
        default=None,
        metavar="P_GB,P_BG",
        help="Gilbert-Elliott loss: good->bad and bad->good probabilities (loss 1 in bad)",
    )
    n.add_argument("--self-delay", default=None, help="delay on each agent's own state measurement")
    n.add_argument(
        "--link",
        action="append",
        default=[],
        metavar="SRC:DST:DELAY[:LOSS]",
        help="per-link override, e.g. 0:1:50ms:0.2 (repeatable)",
    )


def network_overrides(args: argparse.Namespace) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if args.delay is not None:
        out["delay"] = parse_seconds(args.delay, "--delay")
    if args.jitter is not None:
        out["jitter"] = parse_seconds(args.jitter, "--jitter")
    if args.loss is not None:
        out["loss"] = parse_fraction(args.loss, "--loss")
    if args.self_delay is not None:
        out["self_delay"] = parse_seconds(args.self_delay, "--self-delay")
    if args.burst is not None:
        try:
            p_gb, p_bg = (float(v) for v in args.burst.split(","))
        except ValueError:
            raise ScenarioError(f"--burst: {args.burst!r} must be P_GB,P_BG, e.g. 0.01,0.2") from None
        out["burst"] = {"p_gb": p_gb, "p_bg": p_bg}
    links = []
    for text in args.link:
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


def base_table(args: argparse.Namespace) -> tuple[dict[str, Any], str]:
    """The scenario table (variants applied) and its source name, before overrides."""
    topology = args.topology or "paper"
    if args.scenario:
        path = Path(args.scenario)
        source = str(path)
        data = scenario_mod.read_table(path)
        if args.agents is not None and args.agents != len(data.get("followers", [])):
            raise ScenarioError(f"--agents {args.agents}: {path.name} has {len(data.get('followers', []))} followers")
        # the file's own relative paths (controller file, plant FMUs) are relative to its folder
        return scenario_paths.anchor(
            scenario_mod.apply_variants(data, args.variant, path.name), path.resolve().parent
        ), source
    paper = scenario_mod.read_table(paper_path())
    if topology == "paper":
        if args.agents is not None and args.agents != 3:
            raise ScenarioError(
                f"--agents {args.agents}: the paper topology has exactly 3 followers; "
                "use --topology line|ring|star|random for other sizes"
            )
        return scenario_mod.apply_variants(paper, args.variant, "paper.toml"), str(paper_path())
    n = args.agents if args.agents is not None else 3
    table = scenario_mod.apply_variants(
        paper, [v for v in args.variant if v not in ("formation", "pt30")], "paper.toml"
    )
    try:
        data = generated(table, topology, n, seed=int(args.seed or table["run"].get("seed", 0)))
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


def resolve(args: argparse.Namespace) -> Scenario:
    """The validated scenario of a command line; an override that makes it invalid is named by
    its flag (``--h 0: must be > 0``), not by the scenario file it was applied to."""
    data, source = base_table(args)
    run = {key: getattr(args, key, None) for key in ("h", "duration", "seed", "clock", "rtf")}
    network = network_overrides(args)
    try:
        return scenario_mod.from_dict(
            scenario_mod.with_overrides(data, run=run, controller=args.controller, network=network), source
        )
    except ScenarioError as exc:
        raise _blame_flags(exc, data, source, _flags(args, run, network)) from None


def _flags(args: argparse.Namespace, run: dict[str, Any], network: dict[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    """Each override given, as (``--flag value`` as typed, its with_overrides arguments)."""
    out = [
        (f"--{key} {value:g}" if isinstance(value, float) else f"--{key} {value}", {"run": {key: value}})
        for key, value in run.items()
        if value is not None
    ]
    if args.controller is not None:
        out.append((f"--controller {args.controller}", {"controller": args.controller}))
    for key, value in network.items():
        flag = _NETWORK_FLAGS[key]
        typed = getattr(args, flag)
        out.append(
            (
                f"--{flag.replace('_', '-')} {' '.join(typed) if isinstance(typed, list) else typed}",
                {"network": {key: value}},
            )
        )
    return out


def _blame_flags(
    exc: ScenarioError, data: dict[str, Any], source: str, flags: list[tuple[str, dict[str, Any]]]
) -> ScenarioError:
    """The error of ``exc`` named by the override flag(s) that cause it (the file's own error as is)."""
    if not flags:
        return exc
    try:
        scenario_mod.from_dict(data, source)
    except ScenarioError:
        return exc  # the scenario is invalid without any override
    for typed, overrides in flags:
        try:
            scenario_mod.from_dict(scenario_mod.with_overrides(data, **overrides), source)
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
