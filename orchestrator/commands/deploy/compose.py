"""``python -m orchestrator compose``: a docker compose file for a scenario (:mod:`orchestrator.containers.compose`)."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from orchestrator.commands import scenario_flags
from orchestrator.containers.compose import (
    _NETEM_KEYS,
    ComposeError,
    check_netem,
    compose_command,
    generate,
    scenario_netem_from,
)
from orchestrator.launch import guards, scenario_choice
from swarm import command_line
from swarm.exit_codes import ExitCode
from swarm.scenario.model import Clock, ScenarioError
from swarm.security.credentials import generate_per_role


def add_run_arguments(group: argparse._ArgumentGroup) -> None:
    """The flags of the run that ``compose`` and ``stack`` share: run id, image, the work guard's
    override, clock, security."""
    group.add_argument("--run", default=None, help="run id (default: <scenario name>)")
    group.add_argument("--image", default="swarm", help="image of every service (default swarm)")
    group.add_argument("--force", action="store_true", help=guards.FORCE_HELP)
    group.add_argument(
        "--clock",
        choices=[c.value for c in Clock],
        default=Clock.LOCKSTEP.value,
        help="default lockstep (it reproduces the paper on any machine; realtime at h = 1 ms misses "
        "deadlines on 2 cores, and a realtime run late on more than 1 %% of its steps is invalid)",
    )
    group.add_argument(
        "--insecure",
        action="store_true",
        help="no credentials: plain TCP, no authentication, no access control (experiments only)",
    )


def _parser() -> argparse.ArgumentParser:
    p = command_line.ArgumentParser(
        prog="python -m orchestrator compose",
        description="Generate a docker compose file for a scenario: one container per robot, the Zenoh "
        "router, the recorder and the orchestrator, on one compose network.",
        epilog="Then: docker compose -f FILE up --exit-code-from orchestrator",
    )
    scenario_flags.add_arguments(p)
    c = p.add_argument_group("compose")
    c.add_argument("--out", required=True, help="the compose file to write (the scenario goes next to it)")
    add_run_arguments(c)
    c.add_argument(
        "--data",
        default=None,
        help="host folder mounted at /data for the outputs (default runs/<run> next to the file)",
    )
    c.add_argument(
        "--recorder",
        choices=["router", "process"],
        default="router",
        help="who records the run: the router's own process (default, as in up) or a container of its own",
    )
    c.add_argument(
        "--publish-router",
        default=None,
        metavar="[IP:]PORT",
        help="publish the router's port on the host, for agents on other hosts",
    )
    c.add_argument(
        "--no-variables",
        action="store_true",
        help="write plain values instead of ${VAR:-default} environment references",
    )
    n = p.add_argument_group("real network impairment (tc netem in each agent container, NET_ADMIN)")
    n.add_argument("--netem-delay", default=None, help="e.g. 20ms")
    n.add_argument("--netem-jitter", default=None, help="e.g. 5ms (needs --netem-delay)")
    n.add_argument("--netem-loss", default=None, help="e.g. 1%%")
    n.add_argument(
        "--netem-agents", default=None, metavar="IDS", help="comma-separated agent ids to impair (default: every agent)"
    )
    return p


def _netem_from_args(args: argparse.Namespace) -> dict[str, Any]:
    netem: dict[str, Any] = {}
    for key in _NETEM_KEYS:
        value = getattr(args, f"netem_{key}")
        if value is not None:
            netem[key] = value
    if args.netem_agents is not None:
        try:
            netem["agents"] = [int(a) for a in args.netem_agents.split(",") if a.strip()]
        except ValueError:
            raise ComposeError(f"--netem-agents: {args.netem_agents!r} must be ids like 1,3") from None
    return netem


def _relative(path: Path, start: Path) -> str:
    """``path`` as compose should see it from the compose file's folder (``./x`` or absolute)."""
    try:
        rel = path.resolve().relative_to(start.resolve())
    except ValueError:
        return str(path.resolve())
    return f"./{rel.as_posix()}"


def main(argv: Sequence[str] | None = None) -> int:
    """Write the compose file and its scenario; print how to run it."""
    args = _parser().parse_args(argv)
    try:
        scenario = scenario_choice.resolve(scenario_flags.choice(args))
        out = Path(args.out)
        if out.suffix not in (".yaml", ".yml"):
            raise ComposeError(f"--out {args.out}: a compose file ends in .yaml or .yml")
        run_id = args.run or scenario.name
        folder = out.parent
        scenario_file = folder / f"{out.stem}.scenario.toml"
        # The flags win over the scenario's [docker.netem], key by key.
        netem = check_netem({**scenario_netem_from(scenario.raw), **_netem_from_args(args)}, "--netem-")
        data = Path(args.data) if args.data else folder / "runs" / run_id
        work = guards.Work(len(scenario.agents), scenario.h, scenario.duration, data / "run.mcap", data)
        guards.warn_forced(guards.check_work(work, force=args.force))
        secrets = folder / f"{out.stem}.secrets"
        text = generate(
            _relative(scenario_file, folder),
            len(scenario.agents) - 1,
            args.topology or "paper",
            run_id,
            args.image,
            _relative(data, folder),
            netem or None,
            clock=Clock(args.clock),
            publish_router=args.publish_router,
            variables=not args.no_variables,
            secrets_dir=None if args.insecure else _relative(secrets, folder),
            recorder=args.recorder,
            data_owner=f"{os.getuid()}:{os.getgid()}",  # the outputs belong to whoever runs this command
        )
    except (ScenarioError, ComposeError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    folder.mkdir(parents=True, exist_ok=True)
    scenario_choice.write_resolved(scenario, scenario_file)
    # Created here (as the invoking user) rather than by the Docker daemon (as root).
    data.mkdir(parents=True, exist_ok=True)
    if not args.insecure:
        generate_per_role(secrets, run_id, len(scenario.agents))
    out.write_text(text)
    print(f"wrote {out} ({len(scenario.agents)} agents, run {run_id}) and {scenario_file}")
    tool = " ".join(compose_command() or ["docker", "compose"])
    print(f"run:      {tool} -f {out} up --exit-code-from orchestrator")
    print(f"clean up: {tool} -f {out} down -v --remove-orphans")
    print(f"outputs:  {data}/run.mcap, metrics.json, trajectories.csv")
    print(
        "security: "
        + (
            "NONE (--insecure)"
            if args.insecure
            else f"fresh credentials in {secrets}/<role> (mutual TLS, passwords, access rules)"
        )
    )
    return ExitCode.OK
