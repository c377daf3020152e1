"""Access control and the agents' own checks (issue 9), with real routers, sessions and swarms.

- A router started with a run's credentials admits only the run's roles (mutual TLS + user/password)
  and lets each role do only what ``swarm.security.acl`` allows (Zenoh's ``access_control``, default deny).
- In a mesh, each peer enforces the same rules on its own ingress.
- A second holder of agent 2's credential is a second session of agent 2's role: the router names it
  and a secure run stops at once (exit 3, naming agent 2), even when its samples copy agent 2's
  session id into their source info (the recipe of issue 16); an ``--insecure`` run rejects garbage
  and forged Stop/Grant/Topology/StateSample messages by the agents' own checks, counts them and
  records them, and equals the reference.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
import zenoh

from agents import session as session_mod
from orchestrator.launch.impostors import IMPOSTOR, ImpostorWatch, agents_named
from orchestrator.launch.router import free_port
from orchestrator.launch.security import INSECURE
from orchestrator.record import recording
from swarm.analysis.trajectory import Trajectory
from swarm.scenario.model import load
from swarm.security.credentials import Credential, CredentialError, generate
from swarm.wire import keys
from tests.support import (
    REPO,
    Drained,
    assert_same,
    kill_run,
    no_orphans,
    reference_of,
    router_endpoint,
    up_background,
    wait_for_line,
    wait_for_pid,
)

RUN = "t-acl"
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def secrets(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return generate(tmp_path_factory.mktemp("acl") / "secrets", RUN, 4)


@pytest.fixture(scope="module")
def router(secrets: Path) -> Iterator[str]:
    """A router process with the run's credentials; its endpoint."""
    endpoint = f"tls/127.0.0.1:{free_port()}"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "orchestrator",
            "router",
            "--listen",
            endpoint,
            "--run",
            RUN,
            "--credentials",
            str(secrets),
        ],
        cwd=REPO,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        Drained(proc, "ready")
        yield endpoint
    finally:
        proc.terminate()
        proc.wait(10)


def _config(endpoint: str, cred: Credential | None, mode: str = "client") -> zenoh.Config:
    cfg = session_mod.config(mode, connect=[endpoint], credential=cred, gossip=False)
    cfg.insert_json5("connect/timeout_ms", "1500")  # a refused session fails after this
    return cfg


def _open(endpoint: str, secrets: Path, role: str) -> zenoh.Session:
    return zenoh.open(_config(endpoint, Credential.load(secrets, role)))


def _wait(what: str, done: Callable[[], bool], timeout: float = 10.0) -> None:
    deadline = time.monotonic() + timeout
    while not done():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.01)


def _wait_subscribed(session: zenoh.Session, key: str) -> None:
    """Wait until a publisher of ``session`` on ``key`` matches a subscriber."""
    pub = session.declare_publisher(key)
    try:
        _wait(f"a subscriber of {key}", lambda: pub.matching_status.matching)
    finally:
        pub.undeclare()


def test_sessions_without_the_runs_credentials_are_refused(router: str, secrets: Path, tmp_path: Path) -> None:
    with pytest.raises(zenoh.ZError):  # no certificate, no password
        zenoh.open(_config(router, None))
    wrong = _config(router, Credential.load(secrets, "agent-2"))
    wrong.insert_json5("transport/auth/usrpwd/password", json.dumps("not agent 2's password"))
    with pytest.raises(zenoh.ZError):
        zenoh.open(wrong)
    other_run = generate(tmp_path / "other", RUN, 4)  # same roles, another run's CA and passwords
    with pytest.raises(zenoh.ZError):
        zenoh.open(_config(router, Credential.load(other_run, "agent-2")))
    with pytest.raises(CredentialError, match="tcp/127.0.0.1:1: with credentials .* must be tls/"):
        session_mod.config("client", connect=["tcp/127.0.0.1:1"], credential=Credential.load(secrets, "agent-2"))
    with pytest.raises(CredentialError, match=r"agent-9\.pem: cannot read"):
        Credential.load(secrets, "agent-9")


def test_each_role_publishes_only_its_own_keys(router: str, secrets: Path) -> None:
    """Agent 2 may put its own keys only; the operator ctl/impair only; nobody else's token."""
    got: list[str] = []
    observer = _open(router, secrets, "recorder")
    agent2 = _open(router, secrets, "agent-2")
    operator = _open(router, secrets, "operator")
    orchestrator = _open(router, secrets, "orchestrator")
    try:
        observer.declare_subscriber(keys.everything(RUN), lambda s: got.append(str(s.key_expr)))
        _wait_subscribed(agent2, keys.state(RUN, 2))
        forbidden = [
            keys.state(RUN, 3),
            keys.telemetry(RUN, 3),
            keys.status(RUN, 1),
            keys.event(RUN, 0),
            keys.ctl(RUN, "stop"),
            keys.ctl(RUN, "grant"),
            keys.ctl(RUN, "topology"),
            keys.ctl(RUN, "impair"),
        ]
        for key in forbidden:
            agent2.put(key, b"forged")
        operator.put(keys.ctl(RUN, "stop"), b"forged")
        agent2.put(keys.state(RUN, 2), b"own")  # Zenoh keeps one session's order: it comes last
        operator.put(keys.ctl(RUN, "impair"), b"request")
        _wait(
            "agent 2's own state and the operator's request",
            lambda: keys.state(RUN, 2) in got and keys.ctl(RUN, "impair") in got,
        )
        assert sorted(got) == sorted([keys.state(RUN, 2), keys.ctl(RUN, "impair")]), got
        # Liveliness: agent 2 may hold alive/2, not alive/3; the orchestrator sees only the former.
        tokens = [agent2.liveliness().declare_token(keys.alive(RUN, i)) for i in (3, 2)]

        def alive() -> set[str]:
            return {
                str(r.ok.key_expr)
                for r in orchestrator.liveliness().get(keys.alive(RUN), timeout=2)
                if r.ok is not None
            }

        _wait("agent 2's token", lambda: keys.alive(RUN, 2) in alive())
        assert alive() == {keys.alive(RUN, 2)}
        for token in tokens:
            token.undeclare()
        # Ping: agent 2 may not answer for agent 3.
        agent2.declare_queryable(keys.ping(RUN, 3), lambda q: q.reply(q.key_expr, b""))
        agent2.declare_queryable(keys.ping(RUN, 2), lambda q: q.reply(q.key_expr, b""))
        asker = _open(router, secrets, "agent-1")
        try:
            _wait("agent 2's ping", lambda: any(r.ok is not None for r in asker.get(keys.ping(RUN, 2), timeout=2)))
            assert not any(r.ok is not None for r in asker.get(keys.ping(RUN, 3), timeout=1))
        finally:
            asker.close()
    finally:
        for s in (observer, agent2, operator, orchestrator):
            s.close()


def test_a_peer_enforces_the_rules_on_its_own_ingress(secrets: Path) -> None:
    """The mesh: no router, agent 1 applies the run's rules to what agent 2 sends it."""
    endpoint = f"tls/127.0.0.1:{free_port()}"
    got: list[str] = []
    listener = session_mod.config(
        "peer", listen=[endpoint], gossip=False, credential=Credential.load(secrets, "agent-1")
    )
    with zenoh.open(listener) as agent1:
        agent1.declare_subscriber(keys.state(RUN, "*"), lambda s: got.append(str(s.key_expr)))  # type: ignore[arg-type]
        stranger = _config(endpoint, None, mode="peer")
        stranger.insert_json5("connect/exit_on_failure", "true")
        with pytest.raises(zenoh.ZError):
            zenoh.open(stranger)
        with zenoh.open(_config(endpoint, Credential.load(secrets, "agent-2"), mode="peer")) as agent2:
            _wait_subscribed(agent2, keys.state(RUN, 2))
            agent2.put(keys.state(RUN, 3), b"forged")
            agent2.put(keys.ctl(RUN, "stop"), b"forged")
            agent2.put(keys.state(RUN, 2), b"own")
            _wait("agent 2's own state", lambda: keys.state(RUN, 2) in got)
    assert got == [keys.state(RUN, 2)]


def _run_with_rogue(tmp_path: Path, run: str, *up_args: str) -> tuple[str, Path]:
    """A 3 s lockstep run of the paper scenario with ``tests/support/rogue.py`` connected to its router (a
    rogue with agent 2's credential in a secure run is a second session of that role: see
    ``test_a_second_holder_of_agent_2s_credential_passing_as_agent_2_stops_the_run_naming_it``)."""
    out = tmp_path / run
    proc = up_background("--duration", "3.0", "--run", run, "--out", str(out), "--no-figures", *up_args)
    rogue = None
    try:
        endpoint = router_endpoint(run)
        wait_for_pid(f"agents follower --id 3 --run {run}")
        rogue = subprocess.Popen(
            [sys.executable, "tests/support/rogue.py", run, endpoint, "30"],
            cwd=REPO,
            stdout=subprocess.PIPE,
            text=True,
        )
        assert rogue.stdout is not None and rogue.stdout.readline().startswith("connected")
        text, _ = proc.communicate(timeout=180)
    finally:
        for p in (proc, rogue):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()
        kill_run(run)
    assert proc.returncode == 0, text
    assert_same(Trajectory.from_csv(out / "trajectories.csv"), reference_of(out))
    return text, out


def _rejected(out: Path) -> dict[tuple[str, str], int]:
    """(key suffix, reason) -> count over the agents, from metrics.json (which comes from the recording)."""
    found: dict[tuple[str, str], int] = {}
    for row in json.loads((out / "metrics.json").read_text())["rejected"]:
        where = (row["key"].split("/", 2)[2], row["reason"])
        found[where] = found.get(where, 0) + row["count"]
    return found


def test_an_insecure_run_rejects_garbage_and_forged_messages_by_its_own_checks(tmp_path: Path) -> None:
    text, out = _run_with_rogue(tmp_path, "t-insecure-run", "--insecure")
    assert INSECURE in text
    rejected = _rejected(out)
    for key in ("ctl/stop", "ctl/grant"):
        assert rejected.get((key, "undecodable"), 0) > 0, rejected
        assert rejected.get((key, "no-source-info"), 0) > 0, rejected
    assert rejected.get(("ctl/topology", "no-source-info"), 0) > 0, rejected
    assert rejected.get(("state/2", "no-source-info"), 0) > 0, rejected
    sc = load(out / "scenario.toml")
    assert sc.n_steps == 3000
    events = [e for e in recording.events(out / "run.mcap") if e.kind == "rejected"]
    assert events and all(e.sender in (0, 1, 2, 3) for e in events)
    assert json.loads((out / "metrics.json").read_text())["security"] == "insecure"
    assert not (out / "secrets").exists()


def test_a_credentials_folder_of_another_run_is_refused_before_anything_starts(tmp_path: Path) -> None:
    old = generate(tmp_path / "old" / "secrets", "t-old-run", 4)
    out = tmp_path / "new"
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "orchestrator",
            "up",
            "--run",
            "t-new-run",
            "--credentials",
            str(old),
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 2, res.stdout + res.stderr
    assert res.stderr.strip().splitlines() == [
        f"error: --credentials {old}: the credentials of run t-old-run, not of run t-new-run; give --run "
        "t-old-run or the folder made for this run"
    ]
    assert not out.exists()


def test_the_router_names_a_session_authenticated_as_a_role_under_another_session_id(secrets: Path) -> None:
    endpoint = f"tls/127.0.0.1:{free_port()}"
    lines: list[str] = []
    cred = Credential.load(secrets, "agent-2")
    router_cfg = session_mod.config("router", listen=[endpoint], credential=Credential.load(secrets, "router"))
    with zenoh.open(router_cfg) as router:
        watch = ImpostorWatch(router, lambda role: cred.zid(role, RUN), lines.append)
        own_cfg = _config(endpoint, cred)
        own_cfg.insert_json5("id", json.dumps(cred.zid("agent-2", RUN)))
        with zenoh.open(own_cfg), zenoh.open(_config(endpoint, cred)) as second:
            _wait("the impostor line", lambda: bool(lines))
            assert len(lines) == 1 and lines[0].startswith(IMPOSTOR), lines
            assert "authenticated as agent-2" in lines[0] and str(second.info.zid()) in lines[0], lines
            assert agents_named(lines[0]) == [2]
        watch.close()


def test_a_second_holder_of_agent_2s_credential_passing_as_agent_2_stops_the_run_naming_it(tmp_path: Path) -> None:
    """The recipe of issue 16 item 3 (agent 2's session id computed from the salt and put in the
    forged samples' source info): the run stops at once, exit 3, naming agent 2's role."""
    run = "t-impostor"
    out = tmp_path / run
    proc = up_background("--duration", "3.0", "--run", run, "--out", str(out), "--no-figures")
    impostor = None
    try:
        endpoint = router_endpoint(run)
        wait_for_pid(f"agents follower --id 3 --run {run}( |$)")
        # after the router's link watch (docs/recipes/security.md: a session that connects while the
        # router opens is not seen; the first agents start beside the router)
        wait_for_line(out / "logs" / "router.log", "ready")
        impostor = subprocess.Popen(
            [
                *("prlimit", f"--as={4 << 30}", "--"),
                *(sys.executable, "tests/support/impostor.py", run, endpoint, str(out / "secrets"), "60"),
            ],
            cwd=REPO,
            stdout=subprocess.PIPE,
            text=True,
        )
        assert impostor.stdout is not None and impostor.stdout.readline().startswith("connected")
        text, _ = proc.communicate(timeout=120)
        impostor.communicate(timeout=30)
    except BaseException:
        kill_run(run)
        raise
    finally:
        for p in (proc, impostor):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()
    no_orphans(run)
    assert proc.returncode == 3, text
    assert "error: a second session authenticated as agent-2" in text, text
    assert "trajectories.csv" not in text or "FAULTED RUN" in text, text  # never reported as a result
    if (out / "metrics.json").exists():  # (a run stopped before its first step has none)
        doc = json.loads((out / "metrics.json").read_text())
        assert doc["outcome"] == "fault" and doc["outcome_agents"] == [2], doc
    assert recording.read_metadata(out / "run.mcap")["recording"]["security"] == "mtls+usrpwd+acl"
    assert sorted(p.stat().st_mode & 0o777 for p in (out / "secrets").iterdir()) == [0o600] * len(
        list((out / "secrets").iterdir())
    )
