"""The swarm in containers (issue 5): the image, the compose generator, netem, a real compose run.

The first tests need nothing but Python (the generator, the checked-in compose file, the netem
parsing). The ``docker`` ones build the image (the offline path, ``docker/build-offline-base.sh``,
when ``python:3.11-slim`` is not already on the machine: no registry is ever asked), bring the paper
swarm up with compose (3 s of the default lockstep clock at h = 10 ms), check every container's exit code, the MCAP
recording and the orchestrator's outputs, run it again with a real 20 ms delay on every agent's
own egress and check that the latency measured in the recording (the recorder's receive time
against the sender's ``wall_time``, one host, one clock) grew by about that much; then they tear
everything down. Times are printed (``pytest -s``). Environment: ``SWARM_DOCKER_BASE`` forces a
base image (e.g. ``python:3.11-slim``); ``SWARM_DOCKER_IMAGE`` the tag (default ``swarm``).
"""

from __future__ import annotations

import importlib.util
import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml

from orchestrator.commands.deploy import compose as compose_cli
from orchestrator.containers import compose
from orchestrator.containers.compose import ComposeError, generate, paper_compose
from tests.support.docker import engine_turn, say

REPO = Path(__file__).resolve().parents[2]
H, DURATION = 0.01, 3.0
N_STEPS = round(DURATION / H)
NETEM_DELAY_MS = 20.0
SCENARIO_IN = "/scenario/scenario.toml"  # where every container finds the scenario


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, REPO / "docker" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# ---- without Docker ---------------------------------------------------------------------------------


def _services(text: str) -> dict[str, dict]:
    return yaml.safe_load(text)["services"]


def test_checked_in_compose_file_is_the_generators_output():
    assert (REPO / "docker" / "compose.yaml").read_text() == paper_compose(), (
        "docker/compose.yaml is stale: regenerate it with "
        "python -c 'from orchestrator.containers.compose import paper_compose; print(paper_compose(), end=\"\")' "
        "> docker/compose.yaml"
    )


def test_generate_has_one_service_per_role_and_agent():
    text = generate("./s.toml", 5, "ring", "r1", "img", "./out", {"delay": "20ms", "agents": [2, 4]})
    agents = ["leader", *(f"follower-{i}" for i in range(1, 6))]
    assert compose.services(text) == ["router", "orchestrator", *agents]  # the router records
    svc = _services(text)
    router = svc["router"]["command"]
    assert router[router.index("--record") :][:4] == ["--record", "/data/run.mcap", "--scenario", SCENARIO_IN]
    assert svc["router"]["volumes"] == ["./s.toml:/scenario/scenario.toml:ro", "${SWARM_OUT:-./out}:/data"]
    assert all(svc[a]["depends_on"] == ["router"] for a in agents)
    assert all(svc[a]["cap_add"] == ["NET_ADMIN", "SYS_NICE"] for a in agents)
    assert [svc[a]["environment"]["NETEM_DELAY"] for a in agents] == [
        "${NETEM_DELAY:-}",
        "${NETEM_DELAY:-}",
        "${NETEM_DELAY:-20ms}",
        "${NETEM_DELAY:-}",
        "${NETEM_DELAY:-20ms}",
        "${NETEM_DELAY:-}",
    ]  # agents 2 and 4 only
    command = svc["orchestrator"]["command"]
    assert command[command.index("--join") :][:4] == ["--join", "--no-record", "--record", "/data/run.mcap"]
    assert svc["orchestrator"]["volumes"] == ["./s.toml:/scenario/scenario.toml:ro", "${SWARM_OUT:-./out}:/data"]
    plain = generate(
        "./s.toml",
        1,
        run_id="r1",
        image="img",
        out_dir="/abs/out",
        netem=None,
        variables=False,
        publish_router="127.0.0.1:7447",
        recorder="process",
    )
    svc = _services(plain)
    assert compose.services(plain) == ["router", "orchestrator", "recorder", "leader", "follower-1"]
    assert "${" not in plain and "NETEM" not in plain and svc["leader"]["image"] == "img"
    assert svc["recorder"]["volumes"][-1] == "/abs/out:/data" and svc["router"]["ports"] == ["127.0.0.1:7447:7447"]
    assert "--record" not in svc["router"]["command"] and svc["leader"]["depends_on"] == ["router", "recorder"]


def test_yaml_scalars_are_quoted_safely():
    doc = {"a": {"b": 'x: "y" # z', "c": [1, "two", "15", "${X:-1%}"], "d": True, "e": {}, "f": [{"g": "no"}]}}
    text = compose.to_yaml(doc)
    assert yaml.safe_load(text) == doc
    assert "  c: [1, two, '15', '${X:-1%}']\n" in text and "&" not in text  # flow lists, no anchors


@pytest.mark.parametrize(
    ("netem", "message"),
    [
        ({"delay": "20 parsecs"}, "netem.delay: '20 parsecs' is not a netem time"),
        ({"jitter": "5ms"}, "netem.jitter: netem needs a delay"),
        ({"loss": "120%"}, "netem.loss: '120%' is not a percentage"),
        ({"delay": "1ms", "rate": "1mbit"}, "unknown keys ['rate']"),
        ({"delay": "1ms", "agents": ["one"]}, "netem.agents: must be a list of agent ids"),
    ],
)
def test_generate_rejects_bad_netem(netem, message):
    with pytest.raises(ComposeError, match=message.replace("[", r"\[").replace("]", r"\]")):
        generate("./s.toml", 3, netem=netem)


def test_generate_rejects_bad_run_and_size():
    with pytest.raises(ComposeError, match="run id"):
        generate("./s.toml", 3, run_id="no spaces")
    with pytest.raises(ComposeError, match="at least 1"):
        generate("./s.toml", 0)
    with pytest.raises(ComposeError, match="PORT or IP:PORT"):
        generate("./s.toml", 3, publish_router="router.example:7447")


def test_cli_writes_the_compose_file_its_scenario_and_the_data_folder(tmp_path, capsys):
    out = tmp_path / "ring" / "compose.yaml"
    code = compose_cli.main(
        [
            "--agents",
            "5",
            "--topology",
            "ring",
            "--duration",
            "2",
            "--run",
            "ring5",
            "--netem-delay",
            "10ms",
            "--netem-loss",
            "1",
            "--out",
            str(out),
        ]
    )
    assert code == 0, capsys.readouterr().err
    svc = _services(out.read_text())
    assert len([s for s in svc if s.startswith("follower-")]) == 5
    assert svc["router"]["volumes"][:2] == [
        "./compose.scenario.toml:/scenario/scenario.toml:ro",
        "${SWARM_OUT:-./runs/ring5}:/data",
    ]
    assert [s for s, v in svc.items() if v.get("environment", {}).get("NETEM_LOSS") == "${NETEM_LOSS:-1%}"] == [
        "leader",
        *(f"follower-{i}" for i in range(1, 6)),
    ]
    assert (tmp_path / "ring" / "runs" / "ring5").is_dir()
    from swarm.scenario.model import load

    sc = load(out.parent / "compose.scenario.toml")
    assert (len(sc.agents), sc.duration, sc.clock) == (6, 2.0, "lockstep")  # compose's default clock


def test_the_containers_writing_the_outputs_run_as_the_user_who_made_the_file(tmp_path):
    out = tmp_path / "compose.yaml"
    assert compose_cli.main(["--run", "own", "--recorder", "process", "--out", str(out)]) == 0
    svc = _services(out.read_text())
    owner = f"${{SWARM_DATA_OWNER:-{os.getuid()}:{os.getgid()}}}"
    writers = {s for s, v in svc.items() if v.get("environment", {}).get("SWARM_DATA_OWNER") == owner}
    assert writers == {s for s, v in svc.items() if any(m.endswith(":/data") for m in v.get("volumes", []))}
    assert writers == {"orchestrator", "recorder"}


def test_cli_makes_one_credentials_folder_per_container_and_mounts_it_read_only(tmp_path):
    out = tmp_path / "sec" / "compose.yaml"
    assert compose_cli.main(["--agents", "2", "--topology", "ring", "--run", "sec", "--out", str(out)]) == 0
    text = out.read_text()
    svc = _services(text)
    secrets = out.parent / "compose.secrets"
    roles = ["router", "orchestrator", "recorder", "agent-0", "agent-1", "agent-2"]
    for service, role in zip(svc, ["router", "orchestrator", "agent-0", "agent-1", "agent-2"], strict=True):
        assert f"./compose.secrets/{role}:/credentials:ro" in svc[service]["volumes"]
    for role in roles:  # the recorder's folder is made too (used with --recorder process)
        files = sorted(p.name for p in (secrets / role).iterdir())
        assert f"{role}.key" in files and not [f for f in files if f.endswith(".key") and f != f"{role}.key"]
        assert all((secrets / role / f).stat().st_mode & 0o777 == 0o600 for f in files)
    assert sorted(p.name for p in (secrets / "router").iterdir()) == sorted(
        ["access_control.json", "ca.pem", "passwords", "router.json", "router.key", "router.pem", "salt"]
    )
    assert "tcp/" not in text and "tls/router:7447" in svc["leader"]["command"] and "--insecure" not in text
    assert "${SWARM_RUN" not in text  # the access rules name the run
    plain = tmp_path / "plain" / "compose.yaml"
    assert (
        compose_cli.main(["--agents", "2", "--topology", "ring", "--run", "sec", "--out", str(plain), "--insecure"])
        == 0
    )
    assert "tls/" not in plain.read_text() and "--insecure" in plain.read_text()
    assert not (plain.parent / "compose.secrets").exists()


def test_cli_reads_the_scenarios_docker_netem_table_and_flags_win(tmp_path):
    scenario = tmp_path / "s.toml"
    scenario.write_text(
        (REPO / "scenarios" / "paper.toml").read_text()
        + '\n[docker.netem]\ndelay = "30ms"\njitter = "3ms"\nagents = [1]\n'
    )
    out = tmp_path / "c.yaml"
    assert compose_cli.main(["--scenario", str(scenario), "--netem-jitter", "1ms", "--out", str(out)]) == 0
    impaired = {
        s: (v["environment"]["NETEM_DELAY"], v["environment"]["NETEM_JITTER"])
        for s, v in _services(out.read_text()).items()
        if "NETEM_DELAY" in v.get("environment", {})
    }
    assert impaired == {
        "leader": ("${NETEM_DELAY:-}", "${NETEM_JITTER:-}"),
        "follower-1": ("${NETEM_DELAY:-30ms}", "${NETEM_JITTER:-1ms}"),
        **{f"follower-{i}": ("${NETEM_DELAY:-}", "${NETEM_JITTER:-}") for i in (2, 3)},
    }


def test_cli_bad_input_is_one_clear_line(tmp_path, capsys):
    assert compose_cli.main(["--netem-jitter", "5ms", "--out", str(tmp_path / "c.yaml")]) == 2
    assert capsys.readouterr().err.strip() == (
        "error: --netem-jitter: netem needs a delay with a jitter (e.g. delay 20ms jitter 5ms)"
    )
    assert compose_cli.main(["--out", str(tmp_path / "c.txt")]) == 2
    assert "ends in .yaml" in capsys.readouterr().err
    assert not (tmp_path / "c.yaml").exists()


def test_netem_nfqueue_parses_netem_units():
    nfq = _load("netem_nfqueue")
    assert nfq.parse_time("20ms") == pytest.approx(0.02)
    assert nfq.parse_time("1.5s") == pytest.approx(1.5)
    assert nfq.parse_time("500us") == pytest.approx(5e-4)
    assert nfq.parse_time("7") == pytest.approx(0.007)
    assert nfq.parse_percent("1%") == pytest.approx(0.01)
    with pytest.raises(ValueError, match="not a time"):
        nfq.parse_time("soon")
    with pytest.raises(ValueError, match="not a percentage"):
        nfq.parse_percent("101%")


def _entrypoint(grace: str, code: str) -> int:
    """Exit status of docker/entrypoint.sh running ``python -c code`` on this host (no impairment, no
    barrier, no user switch) with SWARM_TERM_GRACE=grace."""
    env = {
        k: v
        for k, v in os.environ.items()
        if not k.startswith(("NETEM_", "SWARM_WAIT", "SWARM_ROUTER", "SWARM_CREDENTIALS", "SWARM_NICE"))
    }
    env.update(SWARM_RUN_AS="root", SWARM_TERM_GRACE=grace)
    return subprocess.run(
        ["bash", str(REPO / "docker" / "entrypoint.sh"), sys.executable, "-c", code],
        env=env,
        capture_output=True,
        timeout=60,
    ).returncode


@pytest.mark.slow
def test_entrypoint_keeps_the_commands_status_when_a_stop_signal_lands_as_it_ends():
    """Compose's abort (SIGTERM) lands while the recorder ends by itself: its 0 must stay 0, not 143
    (bash loses a child's status reaped during a signal-interrupted wait; CI saw it once)."""
    signal_the_entrypoint = "import os, signal, time; os.kill(os.getppid(), signal.SIGTERM); "
    assert [_entrypoint("5", signal_the_entrypoint + "os._exit(0)") for _ in range(15)] == [0] * 15
    assert _entrypoint("5", signal_the_entrypoint + "time.sleep(0.5); os._exit(3)") == 3  # ends within the grace
    ignores_the_grace = signal_the_entrypoint + "time.sleep(30)"
    assert _entrypoint("1", ignores_the_grace) == 128 + 15  # passed on after 1 s: Python's default action


# ---- with Docker ------------------------------------------------------------------------------------


def _run(cmd: list[str], timeout: float, **kw) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, **kw)


@pytest.fixture(scope="module")
def docker_image(docker_image: str) -> Iterator[str]:
    """The session's image (tests/e2e/conftest.py); the compose tests also need a compose tool, and
    the engine to themselves for the module (:func:`tests.support.docker.engine_turn`)."""
    if compose.compose_command() is None:
        pytest.skip("neither `docker compose` nor `docker-compose` is installed")
    with engine_turn("compose tests"):
        yield docker_image


class ComposeRun:
    """One compose project: generate, up (ends by itself), inspect, down."""

    def __init__(self, folder: Path, image: str) -> None:
        self.folder = folder
        self.project = f"swarmtest{os.getpid()}"
        self.file = folder / "compose.yaml"
        self.data = folder / "runs" / "paper"
        assert (
            compose_cli.main(
                [
                    "--h",
                    str(H),
                    "--duration",
                    str(DURATION),
                    "--run",
                    "paper",
                    "--image",
                    image,
                    "--out",
                    str(self.file),
                ]
            )
            == 0
        )
        self.tool = [*(compose.compose_command() or []), "-p", self.project, "-f", str(self.file)]
        self.baseline: dict[int, float] | None = None

    def up(self, env: dict[str, str] | None = None) -> tuple[subprocess.CompletedProcess[str], float]:
        for stale in self.data.glob("*"):
            if stale.is_file():
                stale.unlink()
        t0 = time.monotonic()
        done = _run([*self.tool, "up", "--exit-code-from", "orchestrator"], 300, env={**os.environ, **(env or {})})
        return done, time.monotonic() - t0

    def exit_codes(self) -> dict[str, int]:
        ids = _run([*self.tool, "ps", "-q"], 60).stdout.split()
        fmt = '{{index .Config.Labels "com.docker.compose.service"}} {{.State.ExitCode}}'
        lines = _run(["docker", "inspect", "--format", fmt, *ids], 60).stdout.split("\n") if ids else []
        return {name: int(code) for name, code in (line.split() for line in lines if line.strip())}

    def logs(self, service: str) -> str:
        return _run([*self.tool, "logs", "--no-color", service], 60).stdout

    def down(self) -> None:
        _run([*self.tool, "down", "-v", "--remove-orphans", "-t", "5"], 120)
        label = f"label=com.docker.compose.project={self.project}"
        left = [
            _run(
                ["docker", kind, "ls", "-q", *(["-a"] if kind == "container" else []), "--filter", label], 60
            ).stdout.split()
            for kind in ("container", "network", "volume")
        ]
        assert left == [[], [], []], f"compose left behind (containers, networks, volumes): {left}"


def _latencies_ms(path: Path) -> dict[int, list[float]]:
    from orchestrator.record import recording

    out: dict[int, list[float]] = {}
    for m in recording.iter_messages(path, kinds={"state"}):
        assert m.msg is not None, f"malformed state sample on {m.topic}"
        out.setdefault(int(m.msg.sender), []).append((m.log_time_ns - m.publish_time_ns) / 1e6)
    return out


def _check_run(run: ComposeRun, done: subprocess.CompletedProcess[str]) -> dict[int, tuple[float, float]]:
    """Exit codes, the recording and the outputs of one finished compose run; per agent the 10th
    percentile and the median of the latency (queueing on a loaded machine moves the median by tens of
    ms; the fast tenth of the samples shows the path's own delay)."""
    from orchestrator.record import recording

    assert done.returncode == 0, f"compose up exited {done.returncode}:\n{done.stdout[-4000:]}\n{done.stderr[-2000:]}"
    codes = run.exit_codes()
    services = ["router", "orchestrator", "leader", "follower-1", "follower-2", "follower-3"]
    failed = [s for s in services if codes.get(s) != 0]
    assert not failed, f"exit codes {codes}; the logs of {failed}:\n" + "\n".join(
        f"--- {s}:\n{run.logs(s)[-3000:]}" for s in failed
    )
    # the orchestrator leaves first (the agents outlive it, SWARM_OUTLIVE_ORCHESTRATOR), so its table
    # reaches compose's console before --exit-code-from stops the others
    assert "| swarm |" in done.stdout, done.stdout[-4000:]
    mcap = run.data / "run.mcap"
    assert recording.is_finished(mcap)
    latencies = _latencies_ms(mcap)  # per message (the leader sends lookahead batches)
    states = recording.per_agent_states(mcap)
    assert {a: len(v) for a, v in states.items()} == dict.fromkeys(range(4), N_STEPS)
    summary = recording.summary(mcap)
    assert summary["malformed"] == {}
    assert summary["per_message"]["Stop"] == 1
    metrics = json.loads((run.data / "metrics.json").read_text())
    assert metrics["run"] == "paper"
    assert metrics["security"] == "mtls+usrpwd+acl" and metrics["rejected"] == []
    assert (run.data / "trajectories.csv").stat().st_size > 0
    # the outputs belong to whoever ran the command (root included), not to the image's user
    owners = {(p.name, p.stat().st_uid, p.stat().st_gid) for p in [run.data, *run.data.rglob("*")]}
    assert {(u, g) for _, u, g in owners} == {(os.getuid(), os.getgid())}, sorted(owners)
    return {a: (statistics.quantiles(v, n=10)[0], statistics.median(v)) for a, v in latencies.items()}


@pytest.fixture(scope="module")
def compose_run(docker_image, tmp_path_factory):
    run = ComposeRun(tmp_path_factory.mktemp("compose"), docker_image)
    try:
        yield run
    finally:
        run.down()


@pytest.mark.docker
@pytest.mark.timeout(1800)
def test_paper_swarm_runs_in_containers_and_is_recorded(compose_run):
    done, wall = compose_run.up()
    medians = _check_run(compose_run, done)
    say(
        f"compose run ({DURATION:g} s lockstep, h = {H:g} s): {wall:.1f} s wall; "
        f"latency per agent (10th percentile / median) "
        f"{', '.join(f'{a}: {p:.2f} / {m:.2f} ms' for a, (p, m) in medians.items())}"
    )
    compose_run.baseline = medians


@pytest.mark.docker
@pytest.mark.timeout(900)
def test_the_checked_in_compose_file_reproduces_the_paper(docker_image, tmp_path):
    """`docker compose -f docker/compose.yaml up`: the paper's 10 s at h = 1 ms in containers, and its
    numbers: every follower's position errors inside +-0.05 by 0.8 s and within 0.03 over [3, 10] s."""
    project = f"swarmpaper{os.getpid()}"
    tool = [*(compose.compose_command() or []), "-p", project, "-f", str(REPO / "docker" / "compose.yaml")]
    env = {**os.environ, "SWARM_IMAGE": docker_image, "SWARM_OUT": str(tmp_path / "data")}
    try:
        t0 = time.monotonic()
        done = _run([*tool, "up", "--exit-code-from", "orchestrator"], 800, env=env)
        wall = time.monotonic() - t0
        assert done.returncode == 0, f"compose up exited {done.returncode}:\n{done.stdout[-4000:]}"
    finally:
        _run([*tool, "down", "-v", "--remove-orphans", "-t", "5"], 120, env=env)
    doc = json.loads((tmp_path / "data" / "metrics.json").read_text())
    assert doc["outcome"] == "ok" and doc["clock"] == "lockstep" and doc["n_steps"] == 10000
    assert doc["recorded_states"] == dict.fromkeys(map(str, range(4)), 10000)
    for i, f in doc["followers"].items():
        assert f["position"]["settle_time"] <= 0.8, (i, f["position"])
        assert f["ex"]["steady_max"] <= 0.03 and f["ey"]["steady_max"] <= 0.03, (i, f["ex"], f["ey"])
        assert f["consensus_reached"], i
    worst = max(max(f["ex"]["steady_max"], f["ey"]["steady_max"]) for f in doc["followers"].values())
    say(
        f"docker/compose.yaml: the paper in {wall:.0f} s wall ({doc['steps_per_s']:,.0f} steps/s); worst settle "
        f"{max(f['position']['settle_time'] for f in doc['followers'].values()):.3f} s, worst steady {worst:.3f}"
    )


@pytest.mark.docker
@pytest.mark.timeout(600)
def test_netem_delay_on_every_agent_shows_in_the_recorded_latency(compose_run, docker_image):
    if compose_run.baseline is None:  # run alone (-k): measure the plain run first
        done, _ = compose_run.up()
        compose_run.baseline = _check_run(compose_run, done)
    baseline = compose_run.baseline
    probe = _run(
        [
            "docker",
            "run",
            "--rm",
            "--cap-add",
            "NET_ADMIN",
            "-e",
            "NETEM_DELAY=1ms",
            "-e",
            "NETEM_MODE=auto",
            docker_image,
            "true",
        ],
        120,
    )
    if probe.returncode != 0:
        pytest.skip(f"no link impairment possible in a container here: {probe.stderr.strip()[-400:]}")
    mode = "tc netem" if "tc netem on eth0" in probe.stderr else "nfqueue delayer (no sch_netem in this kernel)"
    done, wall = compose_run.up({"NETEM_DELAY": f"{NETEM_DELAY_MS:g}ms"})
    medians = _check_run(compose_run, done)
    for agent in ("leader", "follower-1", "follower-2", "follower-3"):
        assert f"delay={NETEM_DELAY_MS:g}ms" in compose_run.logs(agent) or "netem delay" in compose_run.logs(agent)
    grown = {a: medians[a][0] - baseline[a][0] for a in medians}
    say(
        f"netem {NETEM_DELAY_MS:g} ms via {mode}: {wall:.1f} s wall; 10th percentile of the latency grew by "
        f"{', '.join(f'{a}: {g:.1f} ms' for a, g in grown.items())}"
    )
    for agent, extra in grown.items():
        # One-way: the sample leaves the agent 20 ms late (TCP adds a little on top).
        assert 0.75 * NETEM_DELAY_MS <= extra <= NETEM_DELAY_MS + 40, (agent, baseline[agent], medians[agent])


@pytest.mark.docker
@pytest.mark.timeout(600)
def test_an_agent_on_another_network_joins_by_configuration_alone(compose_run, docker_image):
    """Follower 3 runs outside the compose network (as on another host): it reaches the router by
    its address through ZENOH_CONFIG_OVERRIDE alone; its `--connect tls/router:7447` does not even
    resolve there. It brings its own credential (the folder the generator made for agent 3)."""
    run = compose_run
    hostb = f"{run.project}-hostb"
    follower = f"{run.project}-follower-3"
    for stale in run.data.glob("*"):
        if stale.is_file():
            stale.unlink()
    assert _run(["docker", "network", "create", hostb], 60).returncode == 0
    router = None
    try:
        started = _run([*run.tool, "up", "-d", "router", "orchestrator", "leader", "follower-1", "follower-2"], 180)
        assert started.returncode == 0, started.stderr
        router = _run([*run.tool, "ps", "-q", "router"], 60).stdout.strip()
        assert _run(["docker", "network", "connect", hostb, router], 60).returncode == 0
        ip = _run(
            ["docker", "inspect", "-f", f'{{{{(index .NetworkSettings.Networks "{hostb}").IPAddress}}}}', router], 60
        ).stdout.strip()
        agent = _run(
            [
                "docker",
                "run",
                "--rm",
                "--name",
                follower,
                "--network",
                hostb,
                "--cap-add",
                "NET_ADMIN",
                "-e",
                f'ZENOH_CONFIG_OVERRIDE=connect/endpoints=["tls/{ip}:7447"]',
                "-e",
                "SWARM_WAIT_FOR=swarm/paper/event/compose-probe",
                "-e",
                "SWARM_CREDENTIALS=/credentials",
                "-v",
                f"{run.folder / 'compose.secrets' / 'agent-3'}:/credentials:ro",
                "-v",
                f"{run.folder / 'compose.scenario.toml'}:/scenario/scenario.toml:ro",
                docker_image,
                "python",
                "-m",
                "agents",
                "follower",
                "--id",
                "3",
                "--run",
                "paper",
                "--scenario",
                "/scenario/scenario.toml",
                "--connect",
                "tls/router:7447",
                "--clock",
                "lockstep",
            ],
            240,
        )
        assert agent.returncode == 0, agent.stderr[-2000:]
        orchestrator = _run([*run.tool, "ps", "-q", "orchestrator"], 60).stdout.strip()
        waited = _run(["docker", "wait", orchestrator], 120)
        assert waited.stdout.strip() == "0", run.logs("orchestrator")[-3000:]
        from orchestrator.record import recording

        states = recording.per_agent_states(run.data / "run.mcap")
        assert {a: len(v) for a, v in states.items()} == dict.fromkeys(range(4), N_STEPS)
        say(f"follower 3 on network {hostb} joined through tls/{ip}:7447 (ZENOH_CONFIG_OVERRIDE)")
    finally:
        _run(["docker", "rm", "-f", follower], 60)
        _run([*run.tool, "stop", "-t", "5"], 120)
        if router:
            _run(["docker", "network", "disconnect", "-f", hostb, router], 60)
        _run(["docker", "network", "rm", hostb], 60)
