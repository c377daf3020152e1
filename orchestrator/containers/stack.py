"""A stack file for ``docker stack deploy``: the swarm as Docker Swarm mode services, across hosts.

Docker Swarm mode is the cluster engine inside every Docker engine (``docker swarm init`` on one
host, ``docker swarm join`` on the others). The stack holds one service per role of
:mod:`orchestrator.containers.roles` (router, orchestrator, leader, one per follower), each of
one task, on one attachable overlay network. What the stack does differently from a compose file,
and why:

- **Where things come from.** Swarm services may run on any node, so nothing is bind-mounted
  from the host except the outputs: the scenario is a Docker *config* (the swarm hands it to every
  node that runs a task), and each role's credentials are a Docker *secret* of its own, mounted
  only into that role's service (``/run/secrets/<role>``, readable by root only; the image's
  entrypoint unpacks it into a private folder for the unprivileged user). A secret is one file,
  so a role's credentials travel as one tar archive.
- **The outputs land where the user deployed.** The router (which records the run into
  ``run.mcap``) and the orchestrator (``up --join``, which writes ``metrics.json``, the
  trajectories and the figures) both bind-mount the stack's ``outputs`` folder at ``/data`` and are
  placed on the node that holds it: by default a manager (``docker stack deploy`` runs on one), or
  the node given with ``home``. The agents may run anywhere.
- **Placement.** An agent may be pinned to a node by hostname, or by any constraint
  (``node.labels.site == lab``); the others go where Swarm's scheduler puts them: each task on the
  eligible node with the fewest tasks, so the robots spread over the nodes.
- **``endpoint_mode: dnsrr``.** Swarm's default endpoint (a virtual IP per service) is implemented
  with the kernel's IPVS load balancer; on kernels without IPVS (``CONFIG_IP_VS`` unset) nothing
  reaches a service by its virtual IP. With DNS round robin a service's name resolves to its task's
  own address, which is all a one-task service needs, and it works on every kernel.
- **Every role ends by itself** (``restart_policy: condition: none``): the agents at the run's stop,
  the router once its recording is finished (``--exit-after-stop``), the orchestrator once the
  outputs are written; a role whose orchestrator is gone ends too (:mod:`agents.run_watch`).
  ``docker stack rm`` then removes the services, their containers, the network, the config and the
  secrets.
- **No in-container netem.** Swarm services get no extra capability on this engine (``cap_add:
  [NET_ADMIN]`` is not honoured by ``docker stack deploy``), so the compose file's ``tc netem`` on
  each agent's egress is not available here; the scenario's emulated impairments (delays, loss,
  radio, applied inside the agents) are, exactly as with ``up``. A scenario with a
  ``[docker.netem]`` table is refused rather than run without it.
- **No build.** ``docker stack deploy`` ignores ``build:``: the image must already be on every node
  (:func:`image_steps`).

:func:`generate` is the pure text generator; :func:`write` makes the folder it refers to.
"""

from __future__ import annotations

import os
import re
import shutil
import tarfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from orchestrator.containers.compose import scenario_netem_from
from orchestrator.containers.compose_yaml import FileMode, to_yaml
from orchestrator.containers.roles import DATA, SCENARIO, ContainerError, Role, SwarmRoles, check_run_id
from orchestrator.launch import scenario_choice
from swarm.scenario import Scenario
from swarm.scenario.model import Clock
from swarm.security.credentials import generate_per_role

STACK_FILE = "stack.yaml"
SCENARIO_FILE = "scenario.toml"
OUTPUTS = "outputs"  # the folder of the run's outputs, next to the stack file
SECRETS = "secrets"  # one credentials archive per role, next to the stack file
SECRET_MODE = FileMode(0o400)
NETWORK = "swarm"
_NODE = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,252}")
_CONSTRAINT = re.compile(r"^\s*(node|engine)\.[A-Za-z0-9._-]+\s*(==|!=)\s*\S.*$")


@dataclass(frozen=True)
class Placement:
    """Where the services go. ``home``: the node of the router and the orchestrator (they hold the
    outputs folder); None: a manager. ``agents``: agent id -> a node's hostname or a constraint."""

    home: str | None = None
    agents: Mapping[int, str] = field(default_factory=dict)


def constraint(node: str, where: str) -> str:
    """A placement constraint: a node's hostname (``node.hostname == NAME``) or a constraint as it
    is (``node.labels.site == lab``); ``where`` names the input in the error."""
    text = node.strip()
    if _CONSTRAINT.match(text):
        return text
    if _NODE.fullmatch(text):
        return f"node.hostname == {text}"
    raise ContainerError(f"{where}: {node!r} is neither a node's hostname nor a constraint like node.labels.site==lab")


def parse_place(items: list[str], n_agents: int) -> Placement:
    """``--place`` values: ``AGENT=NODE`` (an agent id 0..n-1, 0 the leader) or ``home=NODE``."""
    home: str | None = None
    agents: dict[int, str] = {}
    for item in items:
        key, sep, node = item.partition("=")
        if not sep or not node.strip():
            raise ContainerError(f"--place {item!r}: expected AGENT=NODE or home=NODE, e.g. 2=worker-b")
        key = key.strip()
        if key == "home":
            home = constraint(node, f"--place {item}")
            continue
        if not key.isdigit() or int(key) >= n_agents:
            raise ContainerError(f"--place {item!r}: {key!r} is not an agent id of this swarm (0..{n_agents - 1})")
        agents[int(key)] = constraint(node, f"--place {item}")
    return Placement(home, agents)


def _deploy(role: Role, placement: Placement) -> dict[str, Any]:
    """A service's ``deploy`` section: one task, DNS round robin, no restart, its placement."""
    if role.writes_outputs:
        where = [placement.home or "node.role == manager"]
    elif role.agent is not None and role.agent in placement.agents:
        where = [placement.agents[role.agent]]
    else:
        where = []
    deploy: dict[str, Any] = {
        "mode": "replicated",
        "replicas": 1,
        "endpoint_mode": "dnsrr",
        "restart_policy": {"condition": "none"},
    }
    if where:
        deploy["placement"] = {"constraints": where}
    return deploy


@dataclass(frozen=True)
class StackOptions:
    """What a stack is made of besides its scenario: the run id, the image, the clock, security,
    placement, the topology's name (for the file's header), the orchestrator's hang timeout
    (seconds without progress that are a fault; None: ``up``'s default) and every role's Zenoh lease
    (ms; None: 1 s, the processes' own default)."""

    run_id: str
    image: str = "swarm"
    clock: Clock = Clock.LOCKSTEP
    secure: bool = True
    placement: Placement = field(default_factory=Placement)
    topology: str = "paper"
    hang_timeout_s: float | None = None
    lease_ms: int | None = None

    def roles(self, n_followers: int) -> SwarmRoles:
        run = check_run_id(self.run_id)
        return SwarmRoles(
            n_followers, run, self.clock, self.secure, hang_timeout_s=self.hang_timeout_s, lease_ms=self.lease_ms
        )


def generate(n_followers: int, options: StackOptions) -> str:
    """The YAML text of the stack file (compose format 3.8) of a leader and ``n_followers``
    followers; paths are relative to the file's folder (:func:`write` makes what they name)."""
    swarm = options.roles(n_followers)
    placement = options.placement
    unknown = sorted(set(placement.agents) - set(range(n_followers + 1)))
    if unknown:
        raise ContainerError(f"placement: agents {unknown} are not in this swarm (0..{n_followers})")
    services: dict[str, Any] = {}
    secrets: dict[str, Any] = {}
    for role in swarm.all():
        env = dict(role.environment)
        svc: dict[str, Any] = {"image": options.image, "init": True, "command": role.command}
        svc["networks"] = [NETWORK]
        svc["configs"] = [{"source": "scenario", "target": SCENARIO, "mode": FileMode(0o444)}]
        if options.secure:
            svc["secrets"] = [{"source": role.credential, "target": role.credential, "mode": SECRET_MODE}]
            secrets[role.credential] = {"file": f"./{SECRETS}/{role.credential}.tar"}
            env["SWARM_CREDENTIALS"] = f"/run/secrets/{role.credential}"
        if role.writes_outputs:
            svc["volumes"] = [f"./{OUTPUTS}:{DATA}"]
        svc["environment"] = env
        if role.stop_grace_s is not None:
            svc["stop_grace_period"] = f"{role.stop_grace_s}s"
        svc["deploy"] = _deploy(role, placement)
        services[role.service] = svc
    doc: dict[str, Any] = {
        "version": "3.8",
        "services": services,
        "networks": {NETWORK: {"driver": "overlay", "attachable": True}},
        "configs": {"scenario": {"file": f"./{SCENARIO_FILE}"}},
    }
    if secrets:
        doc["secrets"] = secrets
    return _header(n_followers, options) + "\n" + to_yaml(doc)


def _header(n_followers: int, options: StackOptions) -> str:
    lines = [
        f"# A swarm run on Docker Swarm mode: Zenoh router (recording the run), orchestrator, leader, "
        f"{n_followers} follower(s).",
        f"# Topology {options.topology}, run id {options.run_id}, clock {options.clock}. "
        "Generated by `python -m orchestrator stack`.",
        "#",
        "#   docker stack deploy --resolve-image never -c THIS_FILE NAME     (on a manager, from any folder)",
        "#   docker service ps NAME_orchestrator     (Complete: the run is over; its outputs are in ./outputs)",
        "#   docker stack rm NAME",
        "#",
        "# The image must be on every node (`docker stack deploy` builds nothing). Every role ends by",
        "# itself (restart_policy none). endpoint_mode dnsrr: Swarm's virtual IPs need the kernel's IPVS,",
        "# DNS round robin works on any kernel. The router and the orchestrator run on the node holding",
        "# ./outputs (a manager unless placed); the scenario is a Docker config, every node gets it.",
        "# No NET_ADMIN in swarm services: no in-container netem; the scenario's emulated impairments apply.",
        "#",
    ]
    if options.secure:
        lines += [
            "# Security: mutual TLS + user/password + access control (default deny); each role's credentials",
            "# are a Docker secret of its own (./secrets/<role>.tar, made by the generator), mounted only into",
            "# its service. Remove the stack before deploying newly generated credentials under the same NAME.",
        ]
    else:
        lines += ["# Security: NONE (generated with --insecure): anyone on the network may join and command the swarm."]
    return "\n".join(lines) + "\n"


def _archive(folder: Path, dest: Path) -> None:
    """One role's credentials folder as a tar archive ``dest`` (0600; flat, files 0600, owner root)."""
    fd = os.open(dest, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as raw, tarfile.open(fileobj=raw, mode="w") as tar:
        for path in sorted(folder.iterdir()):
            info = tar.gettarinfo(str(path), arcname=path.name)
            info.uid = info.gid = 0
            info.uname = info.gname = "root"
            info.mode = 0o600
            with path.open("rb") as data:
                tar.addfile(info, data)


def credential_archives(folder: Path, run_id: str, n_agents: int, roles: list[str]) -> dict[str, Path]:
    """Fresh credentials of the run, one archive per role of ``roles`` in ``folder`` (0700)."""
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(mode=0o700, parents=True)
    folder.chmod(0o700)
    folders = generate_per_role(folder / ".roles", run_id, n_agents)
    try:
        out = {}
        for role in roles:
            out[role] = folder / f"{role}.tar"
            _archive(folders[role], out[role])
        return out
    finally:
        shutil.rmtree(folder / ".roles")


def write(folder: Path, scenario: Scenario, options: StackOptions) -> Path:
    """Write the stack of ``scenario`` into ``folder``: the stack file, the scenario (a config), the
    ``outputs`` folder and, when secure, fresh credentials (one archive per role). Returns the file.
    Nothing is written when the input is refused."""
    if scenario_netem_from(scenario.raw):
        raise ContainerError(
            "scenario: docker.netem: in-container netem is unavailable in a stack (swarm services get no "
            "NET_ADMIN); remove the table and use the scenario's emulated impairments instead"
        )
    n_followers = len(scenario.agents) - 1
    text = generate(n_followers, options)
    folder.mkdir(parents=True, exist_ok=True)
    scenario_choice.write_resolved(scenario, folder / SCENARIO_FILE)
    # Made here, as the user: the router and the orchestrator then run as its owner (docker/entrypoint.sh).
    (folder / OUTPUTS).mkdir(exist_ok=True)
    if options.secure:
        roles = [role.credential for role in options.roles(n_followers).all()]
        credential_archives(folder / SECRETS, options.run_id, len(scenario.agents), roles)
    else:
        shutil.rmtree(folder / SECRETS, ignore_errors=True)
    out = folder / STACK_FILE
    out.write_text(text)
    return out


def image_steps(image: str) -> list[str]:
    """How the image gets onto every node (no registry needed)."""
    return [
        f"docker build -f docker/Dockerfile -t {image} .     (on one node, from the repository)",
        f"docker save {image} | ssh NODE docker load     (to each other node; or push it to a registry you run)",
    ]
