"""Command line of one agent process (one robot)."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence

import zenoh

from agents import session as session_mod
from agents import start_barrier
from agents.clocks.priority import DEFAULT_RT_PRIORITY
from agents.serve import serve
from plant_fmu.errors import PlantError
from swarm import command_line
from swarm.exit_codes import ExitCode
from swarm.scenario.model import Clock, Scenario, ScenarioError, load
from swarm.security import acl, credentials
from swarm.wire import keys


def parse(argv: Sequence[str] | None) -> argparse.Namespace:
    p = command_line.ArgumentParser(prog="python -m agents", description="Run one robot of a swarm on Zenoh.")
    p.add_argument("role", choices=["leader", "follower"])
    p.add_argument("--id", type=int, required=True, help="agent id: 0 is the leader, followers 1..M")
    p.add_argument("--run", required=True, help="run id (the swarm/<run>/ key namespace)")
    p.add_argument("--scenario", required=True, help="scenario TOML file")
    p.add_argument("--variant", action="append", default=[], help="scenario variant(s) to apply")
    p.add_argument("--connect", action="append", default=[], help="Zenoh endpoint(s) to connect to (the router)")
    p.add_argument(
        "--mode",
        choices=["client", "peer"],
        default="client",
        help="Zenoh mode: client of a router (default), or peer of a full mesh (with --listen)",
    )
    p.add_argument("--listen", action="append", default=[], help="endpoint(s) to listen on (peer mode)")
    p.add_argument("--clock", choices=[c.value for c in Clock], help="default: the scenario's run.clock")
    command_line.add_credentials_flag(p)
    p.add_argument(
        "--rt-priority",
        type=int,
        default=DEFAULT_RT_PRIORITY,
        metavar="N",
        help="realtime clock: run the control loop at SCHED_FIFO priority N where permitted, else at "
        f"nice -N (default {DEFAULT_RT_PRIORITY}; 0 = normal priority)",
    )
    p.add_argument(
        "--start-step",
        type=int,
        default=0,
        metavar="K",
        help="start late, at step K (a robot that joins, or restarts after a crash); in realtime it holds "
        "still until the orchestrator names the step it comes in at",
    )
    p.add_argument(
        "--initial",
        default=None,
        metavar="X1,X2,...",
        help="with --start-step: the plant outputs to start from (default the scenario's initial state)",
    )
    return p.parse_args(argv)


def _late_start(args: argparse.Namespace, scenario: Scenario) -> tuple[int, tuple[float, ...] | None]:
    """``(start step, initial state or None)`` of ``--start-step`` / ``--initial``; ValueError naming the flag."""
    if not 0 <= args.start_step < scenario.n_steps:
        raise ValueError(f"--start-step {args.start_step}: must be a step of the run, 0..{scenario.n_steps - 1}")
    if args.initial is None:
        return args.start_step, None
    n = len(scenario.agents[args.id].plant.outputs)
    try:
        values = tuple(float(v) for v in args.initial.split(","))
    except ValueError:
        raise ValueError(f"--initial {args.initial}: must be {n} numbers separated by commas") from None
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise ValueError(f"--initial {args.initial}: must be {n} finite numbers separated by commas")
    return args.start_step, values


def main(argv: Sequence[str] | None = None) -> int:
    args = parse(argv)
    try:
        keys.check_run_id(args.run)
        scenario = load(args.scenario, args.variant)
    except (ScenarioError, ValueError) as exc:
        print(f"agent {args.id}: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    if not 0 <= args.id < len(scenario.agents):
        print(
            f"agent {args.id}: no such agent in {args.scenario} (agents are 0..{len(scenario.agents) - 1})",
            file=sys.stderr,
        )
        return ExitCode.BAD_INPUT
    if (args.role == "leader") != (args.id == 0):
        print(f"agent {args.id}: role {args.role!r} does not match the id (agent 0 is the leader)", file=sys.stderr)
        return ExitCode.BAD_INPUT
    try:
        start_step, initial = _late_start(args, scenario)
    except ValueError as exc:
        print(f"agent {args.id}: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    role = acl.agent_role(args.id)
    try:
        cfg, cred = session_mod.for_role(
            role,
            args.run,
            args.credentials,
            args.mode,
            args.connect,
            args.listen,
            gossip=False if args.mode == "peer" else None,
        )
        if start_barrier.asked():  # a container's router may still be starting: wait for it as long
            cfg.insert_json5("connect/timeout_ms", str(max(1000, int(start_barrier.timeout_s() * 1000))))
    except (credentials.CredentialError, ValueError) as exc:
        print(f"agent {args.id}: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    try:
        with zenoh.open(cfg) as session:
            not_ready = start_barrier.from_env(session)
            if not_ready is not None:
                print(f"agent {args.id}: {not_ready}", file=sys.stderr)
                return ExitCode.ERROR
            return serve(
                scenario,
                args.id,
                args.run,
                session,
                Clock(args.clock) if args.clock else scenario.clock,
                lambda r: credentials.session_zid(r, args.run, cred),
                args.rt_priority,
                start_step,
                initial,
                mesh=args.mode == "peer",
            )
    except PlantError as exc:
        print(f"agent {args.id}: plant error: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    except KeyboardInterrupt:
        return ExitCode.INTERRUPTED
    except zenoh.ZError as exc:
        print(f"agent {args.id}: Zenoh error: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
