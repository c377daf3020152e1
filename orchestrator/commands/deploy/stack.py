"""``python -m orchestrator stack``: a stack for ``docker stack deploy`` (:mod:`orchestrator.containers.stack`).

python -m orchestrator stack --agents 3 --topology paper --out runs/stack
docker stack deploy --resolve-image never -c runs/stack/stack.yaml paper
docker service ps paper_orchestrator        # Complete: outputs in runs/stack/outputs
docker stack rm paper
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

from orchestrator.commands import scenario_flags
from orchestrator.commands.deploy.compose import add_run_arguments
from orchestrator.containers import stack
from orchestrator.containers.roles import ContainerError
from orchestrator.launch import guards, scenario_choice
from swarm import command_line
from swarm.exit_codes import ExitCode
from swarm.scenario import ScenarioError
from swarm.scenario.model import Clock


def _parser() -> command_line.ArgumentParser:
    p = command_line.ArgumentParser(
        prog="python -m orchestrator stack",
        description="Generate a stack for Docker Swarm mode (docker stack deploy): the Zenoh router, the "
        "orchestrator and one service per robot on an overlay network, across the swarm's nodes; each "
        "role's credentials a Docker secret of its own.",
        epilog="Then, on a manager: docker stack deploy --resolve-image never -c DIR/stack.yaml NAME",
    )
    scenario_flags.add_arguments(p)
    s = p.add_argument_group("stack")
    s.add_argument(
        "--out", required=True, metavar="DIR", help="folder of the stack (stack.yaml, scenario, secrets, outputs)"
    )
    add_run_arguments(s)
    s.add_argument(
        "--place",
        action="append",
        default=[],
        metavar="AGENT=NODE",
        help="run agent AGENT (0 = the leader) on NODE: a node's hostname or a constraint such as "
        "node.labels.site==lab; home=NODE: the node of the router and the orchestrator, which holds "
        "DIR/outputs (default: a manager). Repeatable; unplaced agents spread over the nodes",
    )
    s.add_argument(
        "--hang-timeout",
        type=float,
        default=None,
        metavar="S",
        help="seconds without progress that the orchestrator calls a hung run (default: up's, 5 s); "
        "more for slow or loaded nodes",
    )
    s.add_argument(
        "--lease-ms",
        type=int,
        default=None,
        metavar="MS",
        help="the Zenoh lease of every role (SWARM_LEASE_MS; default 1000): a process silent that long "
        "is dropped, so give loaded or distant nodes more (10000 held on an emulated second node)",
    )
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Write the stack's folder; print how to get the image onto the nodes, deploy and clean up."""
    args = _parser().parse_args(argv)
    folder = Path(args.out)
    try:
        if folder.suffix in (".yaml", ".yml"):
            raise ContainerError(f"--out {args.out}: give the stack's folder (stack.yaml is written into it)")
        scenario = scenario_choice.resolve(scenario_flags.choice(args))
        run_id = args.run or scenario.name
        outputs = folder / stack.OUTPUTS
        work = guards.Work(len(scenario.agents), scenario.h, scenario.duration, outputs / "run.mcap", outputs)
        guards.warn_forced(guards.check_work(work, force=args.force))
        options = stack.StackOptions(
            run_id,
            args.image,
            Clock(args.clock),
            not args.insecure,
            stack.parse_place(args.place, len(scenario.agents)),
            args.topology or "paper",
            args.hang_timeout,
            args.lease_ms,
        )
        file = stack.write(folder, scenario, options)
    except (ScenarioError, ContainerError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    print(f"wrote {file} ({len(scenario.agents)} agents, run {run_id}, clock {args.clock})")
    for step in stack.image_steps(args.image):
        print(f"image:    {step}")
    print(f"deploy:   docker stack deploy --resolve-image never -c {file} {run_id}     (on a manager)")
    print(f"wait:     docker service ps {run_id}_orchestrator     (Complete: the run is over)")
    print(f"outputs:  {outputs}/run.mcap, metrics.json, trajectories.csv, figures")
    print(f"clean up: docker stack rm {run_id}")
    print(
        "security: "
        + ("NONE (--insecure)" if args.insecure else f"one Docker secret per role, from {folder / stack.SECRETS}")
    )
    return ExitCode.OK
