"""``python -m orchestrator compose``: a docker compose file for any scenario, one container per robot.

The generated file runs the swarm as separate containers on one compose network, each with its
own address: the Zenoh ``router`` (which records the run into the MCAP file from inside its own
process, as ``up`` does by default; ``--recorder process`` gives the ``recorder`` a container of its
own), the ``leader``, ``follower-1`` .. ``follower-N`` and the ``orchestrator`` (``up --join``: it
finds the agents by their liveliness tokens, conducts the run, stops them and writes the outputs).
The clock is lockstep unless realtime is asked for (``--clock realtime``): lockstep reproduces the
paper on any machine, while the realtime clock at h = 1 ms misses deadlines on a 2-core machine
running 6 containers (such a run is reported invalid, exit code 4). Every role ends by itself when
the run's orchestrator is gone (:mod:`agents.run_watch`). The scenario the agents run is written
next to the compose file and mounted read-only; the recording and the metrics land in a host
folder mounted at ``/data``. Every agent container may impair its own egress with ``tc netem``
(``docker/entrypoint.sh``; ``cap_add: [NET_ADMIN]``): from the ``--netem-*`` flags, from the
scenario's ``[docker.netem]`` table, or at ``up`` time from the environment
(``NETEM_DELAY=20ms docker compose -f FILE up``).

Security, as with ``up``: the generator makes the run's credentials in ``<name>.secrets/`` next to
the file, one folder per role (``swarm.security.credentials.generate_per_role``: a container gets its
own role's certificate, key and password and nothing else), mounted read-only at ``/credentials``
(``SWARM_CREDENTIALS``); every link is mutual TLS, the router checks passwords and enforces the
run's access rules. Generating again makes fresh credentials. ``--insecure`` writes a file without
any (plain TCP)::

    python -m orchestrator compose --agents 6 --topology ring --out runs/ring6/compose.yaml
    docker compose -f runs/ring6/compose.yaml up --exit-code-from orchestrator
    docker compose -f runs/ring6/compose.yaml down -v --remove-orphans

The scenario's table ``[docker.netem]`` (``delay = "20ms"``, ``jitter = "5ms"``, ``loss = "1%"``,
optionally ``agents = [1, 3]`` to impair only those agents) is read here; the scenario
validation itself ignores the ``docker`` table. The flags win over the scenario.

:func:`generate` is the pure text generator (the checked-in ``docker/compose.yaml`` is its output,
see :func:`paper_compose`); :func:`main` is the command line.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from collections.abc import Mapping
from typing import Any

import yaml

from orchestrator.containers.compose_yaml import to_yaml
from orchestrator.containers.roles import DATA, ROUTER_PORT, SCENARIO, ContainerError, Role, SwarmRoles, check_run_id
from swarm.scenario.model import Clock

CREDENTIALS = "/credentials"  # where a container finds its role's credentials (read-only)
_NETEM_TIME = re.compile(r"^\s*[0-9]*\.?[0-9]+\s*(us|usec|ms|msec|s|sec)?\s*$")
_NETEM_PERCENT = re.compile(r"^\s*[0-9]*\.?[0-9]+\s*%?\s*$")
_NETEM_KEYS = ("delay", "jitter", "loss")


ComposeError = ContainerError  # bad input to the compose generator (the message names the culprit)


# ---- netem -------------------------------------------------------------------------------------------


def check_netem(netem: Mapping[str, Any] | None, where: str = "netem.") -> dict[str, Any]:
    """Validate a netem table (``delay``/``jitter`` like ``20ms``, ``loss`` like ``1%``, ``agents``).

    ``where`` prefixes the key in error messages (``"docker.netem."``, or ``"--netem-"`` for flags).
    """
    if not netem:
        return {}
    if not isinstance(netem, Mapping):
        raise ComposeError(f'{where.rstrip(".-")}: must be a table like {{delay = "20ms"}}, got {netem!r}')
    unknown = set(netem) - {*_NETEM_KEYS, "agents"}
    if unknown:
        raise ComposeError(
            f"{where.rstrip('.-')}: unknown keys {sorted(unknown)}; allowed: delay, jitter, loss, agents"
        )
    out: dict[str, Any] = {}
    for key in ("delay", "jitter"):
        if netem.get(key) not in (None, ""):
            text = str(netem[key])
            if not _NETEM_TIME.match(text):
                raise ComposeError(f"{where}{key}: {text!r} is not a netem time like 20ms, 1.5s or 500us")
            out[key] = text.replace(" ", "")
    if netem.get("loss") not in (None, ""):
        text = str(netem["loss"])
        if not _NETEM_PERCENT.match(text) or float(text.strip().rstrip("%")) > 100:
            raise ComposeError(f"{where}loss: {text!r} is not a percentage like 1%")
        out["loss"] = text.replace(" ", "") if text.strip().endswith("%") else f"{text.strip()}%"
    if "jitter" in out and "delay" not in out:
        raise ComposeError(f"{where}jitter: netem needs a delay with a jitter (e.g. delay 20ms jitter 5ms)")
    if netem.get("agents") is not None:
        agents = netem["agents"]
        if not isinstance(agents, list) or not all(isinstance(a, int) and a >= 0 for a in agents):
            raise ComposeError(f"{where}agents: must be a list of agent ids, got {agents!r}")
        out["agents"] = sorted(set(agents))
    return out


# ---- the compose document ---------------------------------------------------------------------------


def _env_default(name: str, default: str) -> str:
    """``${NAME:-default}``: compose takes the value from the environment of ``up`` if set."""
    return f"${{{name}:-{default}}}"


def generate(
    scenario_path: str,
    n_followers: int,
    topology: str = "paper",
    run_id: str = "compose",
    image: str = "swarm",
    out_dir: str = "./runs/compose",
    netem: Mapping[str, Any] | None = None,
    *,
    clock: Clock = Clock.LOCKSTEP,
    router_port: int = ROUTER_PORT,
    publish_router: str | None = None,
    variables: bool = True,
    stop_grace_s: int = 30,
    secrets_dir: str | None = None,
    recorder: str = "router",
    data_owner: str | None = None,
) -> str:
    """The YAML text of a compose file for a swarm of one leader and ``n_followers`` followers.

    ``scenario_path`` and ``out_dir`` are host paths as compose resolves them (relative paths are
    relative to the compose file's folder). ``netem`` (``delay``, ``jitter``, ``loss``, optional
    ``agents``) becomes each agent container's default ``NETEM_*`` environment. With
    ``variables`` the image, run id, output folder and netem settings are ``${VAR:-default}``
    references, so ``SWARM_IMAGE``, ``SWARM_RUN``, ``SWARM_OUT``, ``NETEM_DELAY``, ... in the
    environment of ``docker compose up`` override them. ``publish_router`` (e.g. ``"7447"`` or
    ``"127.0.0.1:7447"``) publishes the router's port on the host, for agents on other hosts.
    ``secrets_dir`` (a host path like ``scenario_path``) holds one credentials folder per role,
    mounted read-only at ``/credentials`` in that role's container; None: an insecure swarm.
    ``recorder``: ``"router"`` (the router's process records) or ``"process"`` (a container of its own).
    ``data_owner`` (``"uid:gid"``, the user writing the file): the containers that write to ``/data``
    run as that user when the folder belongs to root (``SWARM_DATA_OWNER``, docker/entrypoint.sh), so
    the outputs belong to whoever made the compose file, root included; None: the folder's owner,
    else the image's user ``swarm``.
    """
    check_run_id(run_id)
    if data_owner is not None and not re.fullmatch(r"\d+:\d+", data_owner):
        raise ComposeError(f"data_owner {data_owner!r} must be UID:GID, e.g. 1000:1000")
    netem = check_netem(netem)
    if publish_router and not re.fullmatch(r"(\d{1,3}(\.\d{1,3}){3}:)?\d{1,5}", publish_router):
        raise ComposeError(f"publish_router {publish_router!r} must be PORT or IP:PORT, e.g. 7447 or 0.0.0.0:7447")
    var = _env_default if variables else (lambda _name, default: default)
    # The credentials' access rules name the run: a secure file fixes its run id.
    run = run_id if secrets_dir else var("SWARM_RUN", run_id)
    swarm = SwarmRoles(n_followers, run, clock, bool(secrets_dir), recorder, router_port, stop_grace_s)
    scenario_mount = f"{scenario_path}:{SCENARIO}:ro"
    data_mount = f"{var('SWARM_OUT', out_dir)}:{DATA}"
    router_env = {"SWARM_ROUTER": var("SWARM_ROUTER", "")} if variables else {}
    in_router = recorder == "router"

    def service(role: Role) -> dict[str, Any]:
        """The compose service of one role: the shared part, the mounts, its credentials folder."""
        env = {**({} if role.service == "router" else router_env), **role.environment}
        volumes = [scenario_mount] if role.reads_scenario else []
        volumes += [data_mount] if role.writes_outputs else []
        if role.writes_outputs and data_owner:
            env["SWARM_DATA_OWNER"] = var("SWARM_DATA_OWNER", data_owner)
        if secrets_dir:
            volumes.append(f"{secrets_dir}/{role.credential}:{CREDENTIALS}:ro")
            env["SWARM_CREDENTIALS"] = CREDENTIALS
        out: dict[str, Any] = {"image": var("SWARM_IMAGE", image), "init": True, "networks": ["swarm"]}
        out["command"] = role.command
        out |= {"volumes": volumes} if volumes else {}
        out["environment"] = env
        out |= {"stop_grace_period": f"{role.stop_grace_s}s"} if role.stop_grace_s is not None else {}
        return out

    # Start-up: the router first; the orchestrator (and a recorder of its own) connect as soon as it
    # listens (their sessions wait for it); each agent waits for the recording (roles.SwarmRoles.agents).
    services: dict[str, Any] = {}
    for role in swarm.all():
        svc = services[role.service] = service(role)
        if role.service == "router" and publish_router:
            svc["ports"] = [f"{publish_router}:{router_port}"]  # "7447" or "127.0.0.1:7447": the host side
        elif role.service in ("orchestrator", "recorder"):
            svc["depends_on"] = ["router"]
        elif role.agent is not None:
            impaired = netem and ("agents" not in netem or role.agent in netem["agents"])
            env = svc["environment"]
            if clock == Clock.REALTIME:
                env["SWARM_NICE"] = "-10"  # the entrypoint raises the agent's priority (see agents.priority)
            for key in _NETEM_KEYS:
                default = str(netem.get(key, "")) if impaired else ""
                if variables or default:
                    env[f"NETEM_{key.upper()}"] = var(f"NETEM_{key.upper()}", default)
            if variables:
                env["NETEM_MODE"] = var("NETEM_MODE", "auto")
            # NET_ADMIN: the netem egress; SYS_NICE: the realtime clock's loop priority (agents.priority;
            # Docker's cgroups allow no SCHED_FIFO here, so the loop runs at nice -10).
            svc["cap_add"] = ["NET_ADMIN", "SYS_NICE"]
            svc["depends_on"] = ["router"] if in_router else ["router", "recorder"]

    scheme = swarm.scheme
    header = [
        f"# A swarm run in containers: Zenoh router{' (recording the run)' if in_router else ', recorder'}, leader, "
        f"{n_followers} follower(s), orchestrator.",
        f"# Topology {topology}, run id {run_id}, clock {clock}. Generated by `python -m orchestrator compose`.",
        "#",
        "#   docker compose -f THIS_FILE up --exit-code-from orchestrator   (docker-compose v1: the same)",
        "#   docker compose -f THIS_FILE down -v --remove-orphans",
        "#",
        "# The run ends by itself: the agents exit at the run's stop, --exit-code-from (which implies",
        "# --abort-on-container-exit) then stops the others (a recording not finalized yet is on SIGTERM)",
        "# and returns the orchestrator's exit code. Outputs: run.mcap, metrics.json, trajectories.csv in",
        "# the /data folder.",
    ]
    if variables:
        header += [
            "#",
            "# Environment of `up`: SWARM_IMAGE, SWARM_RUN, SWARM_OUT (host folder for /data: an absolute path),",
            "# NETEM_DELAY / NETEM_JITTER / NETEM_LOSS / NETEM_MODE (each agent's own egress, needs",
            "# NET_ADMIN; auto = tc netem, or the nfqueue delayer on kernels without sch_netem), and",
            f"# SWARM_ROUTER={scheme}/HOST:7447 to use a router elsewhere (multi-host; with --no-deps).",
        ]
    if variables and data_owner:
        header += [
            f"# SWARM_DATA_OWNER=UID:GID: whom the outputs belong to when the /data folder is root's (default"
            f" {data_owner}, who wrote this file; docker/entrypoint.sh).",
        ]
    if secrets_dir:
        header += [
            "#",
            "# Security: mutual TLS + user/password + access control (default deny); each container",
            f"# mounts its own role's credentials from {secrets_dir}/<role> (made by the generator).",
        ]
    else:
        header += [
            "#",
            "# Security: NONE (generated with --insecure): anyone who reaches the router may join,",
            "# publish and command the swarm.",
        ]
    doc = {
        "services": services,
        "networks": {"swarm": {"driver": "bridge"}},
    }
    return "\n".join(header) + "\n\n" + to_yaml(doc)


def paper_compose() -> str:
    """The checked-in ``docker/compose.yaml``: the paper scenario from the repository, insecure (a
    repository holds no credentials; ``python -m orchestrator compose`` makes a secure file)."""
    return generate("../scenarios/paper.toml", 3, "paper", "compose", "swarm", "../runs/compose", None)


# ---- command line -----------------------------------------------------------------------------------


def scenario_netem_from(raw: Mapping[str, Any]) -> dict[str, Any]:
    """The ``[docker.netem]`` table of a parsed scenario (empty if there is none)."""
    docker = raw.get("docker", {})
    if not isinstance(docker, Mapping):
        raise ComposeError("scenario: docker: must be a table")
    return check_netem(docker.get("netem"), "scenario: docker.netem.")


def compose_command() -> list[str] | None:
    """The compose tool of this machine: ``docker compose`` (v2) if it works, else ``docker-compose``
    (v1, e.g. Debian's package), else None. Both take the same ``-f FILE up/down`` arguments."""
    if shutil.which("docker"):
        probe = subprocess.run(["docker", "compose", "version"], capture_output=True, text=True)
        if probe.returncode == 0:
            return ["docker", "compose"]
    if shutil.which("docker-compose"):
        return ["docker-compose"]
    return None


def services(text: str) -> list[str]:
    """The service names of a compose file, in their order."""
    return list(yaml.safe_load(text)["services"])
