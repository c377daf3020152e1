"""The scenario flags shared by up, reference, check, sweep, compose, stack and bench.

They fill a :class:`~orchestrator.launch.scenario_choice.ScenarioChoice`, field for flag; nothing
below the command line sees argparse.
"""

from __future__ import annotations

import argparse
import dataclasses
from typing import TypeVar

from orchestrator.launch.scenario_choice import ScenarioChoice

Choice = TypeVar("Choice", bound=ScenarioChoice)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The scenario-selection and override flags shared by up, reference, check, sweep, compose."""
    g = p.add_argument_group("scenario")
    g.add_argument("--topology", default=None, help="paper (default) or line, ring, star, random")
    g.add_argument("--agents", type=int, default=None, help="number of followers (the leader is added)")
    g.add_argument("--scenario", default=None, help="a scenario TOML file")
    g.add_argument("--variant", action="append", default=[], help="scenario variant (formation, pt30, ...)")
    g.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="set any scenario value, typed as TOML reads it, e.g. controller.alpha=3, "
        "run.on_agent_loss=continue, followers[0].initial=[1,0,0,0] (repeatable)",
    )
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


def choice(args: argparse.Namespace, kind: type[Choice] = ScenarioChoice) -> Choice:  # type: ignore[assignment]
    """The scenario chosen by a parsed command line, as a ``kind`` (a :class:`ScenarioChoice` or one that
    extends it, e.g. a sweep's options): each field from its flag; flags this command lacks stay unset."""
    given = {f.name: getattr(args, f.name) for f in dataclasses.fields(kind) if hasattr(args, f.name)}
    given["variant"] = tuple(given.get("variant") or ())
    given["link"] = tuple(given.get("link") or ())
    given["settings"] = tuple(getattr(args, "set", None) or ())
    return kind(**given)
