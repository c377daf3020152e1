"""The roles of a swarm run as container services: each one's command line and environment.

One description for ``compose`` (containers on one host) and ``stack`` (Docker Swarm mode, any
number of hosts), so the two files cannot drift apart:

- ``router``: the run's Zenoh router; it also records the run into ``/data/run.mcap`` from inside
  its own process (as ``up`` does by default) unless a ``recorder`` service does;
- ``orchestrator``: ``up --join``: it finds the agents by their liveliness tokens, conducts the run,
  stops them and writes its outputs (metrics, trajectories, figures) to ``/data``;
- ``leader``, ``follower-1`` .. ``follower-N``: one robot each; an agent waits in its own session
  until the recording's subscription reaches the router (``SWARM_AGENT_WAIT_FOR``, on a key only
  the recording matches, :mod:`agents.start_barrier`), so the recording holds every agent from its
  first message.

Every role finds the scenario at :data:`SCENARIO` and, when secure, its own role's credentials
through ``SWARM_CREDENTIALS`` (:mod:`agents.credentials`). What differs between the engines (mounts
or Docker configs and secrets, start order, placement, restart policy, netem) is the generators'
own. No healthchecks: they would ``docker exec`` into the containers every second of the run.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from agents.run_watch import OUTLIVE_ENV
from agents.session import LEASE_ENV
from agents.start_barrier import WAIT_ENV
from orchestrator.launch import child_commands as children
from orchestrator.launch.child_commands import zenoh_flags
from swarm.scenario.model import Clock
from swarm.security import acl
from swarm.wire import keys

ROUTER_PORT = 7447
SCENARIO = "/scenario/scenario.toml"  # where every container finds the run's scenario (read-only)
DATA = "/data"  # the folder of the outputs in the router's and the orchestrator's containers
RECORDING = f"{DATA}/run.mcap"


class ContainerError(ValueError):
    """Bad input to a container file generator (the message names the culprit)."""


def check_run_id(run_id: str) -> str:
    """The run id (:func:`swarm.wire.keys.check_run_id`), or a ContainerError naming it."""
    try:
        return keys.check_run_id(run_id)
    except keys.KeyExprError as exc:
        raise ContainerError(str(exc)) from None


@dataclass(frozen=True)
class Role:
    """One service of a run: what it runs and with which environment."""

    service: str  # router, orchestrator, recorder, leader, follower-N
    credential: str  # whose credentials it holds (swarm.acl): router, orchestrator, recorder, agent-N
    command: list[str]  # after the image's entrypoint
    environment: dict[str, str] = field(default_factory=dict)
    writes_outputs: bool = False  # it mounts the run's output folder at DATA
    reads_scenario: bool = True  # it reads the scenario at SCENARIO
    agent: int | None = None  # the robot's id; None: not a robot
    stop_grace_s: int | None = None  # seconds between SIGTERM and SIGKILL (None: the engine's default)


@dataclass(frozen=True)
class SwarmRoles:
    """The services of one run of a leader and ``n_followers`` followers.

    ``run`` is the run id as the file spells it (compose may write a ``${SWARM_RUN:-id}`` reference
    into an insecure file). ``recorder``: ``"router"`` (the router's process records) or
    ``"process"`` (a service of its own). ``stop_grace_s``: how long a recording role may take to
    finish after a stop signal.
    """

    n_followers: int
    run: str
    clock: Clock = Clock.LOCKSTEP
    secure: bool = True
    recorder: str = "router"
    router_port: int = ROUTER_PORT
    stop_grace_s: int = 30
    hang_timeout_s: float | None = None  # the orchestrator's --hang-timeout (None: up's default)
    lease_ms: int | None = None  # every role's Zenoh lease, SWARM_LEASE_MS (None: each process's default)

    def __post_init__(self) -> None:
        if self.n_followers < 1:
            raise ContainerError(f"n_followers must be at least 1, got {self.n_followers}")
        if self.clock not in tuple(Clock):
            raise ContainerError(f"clock must be realtime or lockstep, got {self.clock!r}")
        if self.recorder not in ("router", "process"):
            raise ContainerError(f"recorder must be router or process, got {self.recorder!r}")
        if self.lease_ms is not None and not self.lease_ms > 0:
            raise ContainerError(f"lease must be a positive number of milliseconds, got {self.lease_ms!r}")
        if self.hang_timeout_s is not None and not self.hang_timeout_s > 0:
            raise ContainerError(f"hang timeout must be a positive number of seconds, got {self.hang_timeout_s!r}")

    @property
    def scheme(self) -> str:
        return "tls" if self.secure else "tcp"

    @property
    def endpoint(self) -> str:
        """Where the other roles reach the router: by its service name."""
        return f"{self.scheme}/router:{self.router_port}"

    @property
    def security(self) -> str:
        """The run's security as its recording's metadata names it."""
        return "mtls+usrpwd+acl" if self.secure else "insecure"

    def _recording_env(self) -> dict[str, str]:
        # A recording process finalizes the MCAP by itself 0.5 s after the run's stop; a SIGTERM from
        # an abort that lands while it exits must not turn a finished recording into exit code 143.
        return {"MALLOC_ARENA_MAX": children.MALLOC_ARENAS, "SWARM_TERM_GRACE": "10"}

    def router(self) -> Role:
        records = self.recorder == "router"
        in_router = children.router_recording(RECORDING, SCENARIO, self.security) if records else []
        listen = f"{self.scheme}/0.0.0.0:{self.router_port}"
        return Role(
            "router",
            acl.ROUTER,
            ["python", *children.router(listen, self.run, "--exit-after-stop", "15", *in_router)],
            self._recording_env() if records else {"MALLOC_ARENA_MAX": children.MALLOC_ARENAS},
            writes_outputs=records,
            reads_scenario=records,
            stop_grace_s=self.stop_grace_s if records else None,
        )

    def orchestrator(self) -> Role:
        command = ["python", "-m", "orchestrator", "up", "--join", "--no-record", "--record", RECORDING]
        command += ["--run", self.run, "--scenario", SCENARIO, "--connect", self.endpoint, "--clock", self.clock]
        command += ["--out", DATA, *([] if self.secure else ["--insecure"])]
        if self.hang_timeout_s is not None:
            command += ["--hang-timeout", f"{self.hang_timeout_s:g}"]
        # Compose's --abort-on-container-exit stops every container once the first one exits (an agent,
        # at the run's stop): the orchestrator still waits for the recording and writes its outputs
        # (docker/entrypoint.sh, SWARM_TERM_GRACE), the other agents still end by themselves.
        grace = {"SWARM_TERM_GRACE": str(self.stop_grace_s - 5)}
        return Role("orchestrator", acl.ORCHESTRATOR, command, grace, True, stop_grace_s=self.stop_grace_s)

    def recording_process(self) -> Role | None:
        """The recorder's own service (None when the router records)."""
        if self.recorder == "router":
            return None
        net = zenoh_flags([self.endpoint])
        command = ["python", *children.recorder(self.run, net, RECORDING, SCENARIO, self.security)]
        return Role("recorder", acl.RECORDER, command, self._recording_env(), True, stop_grace_s=self.stop_grace_s)

    def agents(self) -> list[Role]:
        """The leader (agent 0) and the followers, in their order."""
        wait = {WAIT_ENV: f"swarm/{self.run}/event/compose-probe"}
        out = []
        for agent in range(self.n_followers + 1):
            kind = "leader" if agent == 0 else "follower"
            net = zenoh_flags([self.endpoint])
            out.append(
                Role(
                    "leader" if agent == 0 else f"follower-{agent}",
                    acl.agent_role(agent),
                    ["python", *children.agent(kind, agent, self.run, SCENARIO, net, self.clock)],
                    {**wait, "SWARM_TERM_GRACE": "5", OUTLIVE_ENV: str(self.stop_grace_s)},
                    agent=agent,
                    stop_grace_s=10,
                )
            )
        return out

    def all(self) -> list[Role]:
        """Every service: router, orchestrator, the recorder if it has its own, leader, followers."""
        recorder = self.recording_process()
        roles = [self.router(), self.orchestrator(), *([recorder] if recorder else []), *self.agents()]
        if self.lease_ms is None:
            return roles
        lease = {LEASE_ENV: str(self.lease_ms)}
        return [replace(role, environment={**role.environment, **lease}) for role in roles]
