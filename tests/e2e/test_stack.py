"""The swarm on a real Docker Swarm (issue 15): the paper from ``python -m orchestrator stack``.

A single-node swarm (initialised here when the engine is in none, and left again only then) runs the
paper from the generated stack file: its metrics match the paper's numbers, its trajectory is
bit-identical with ``reference``, every role ends by itself and ``docker stack rm`` leaves nothing of
the run (containers, networks, secrets, configs, volumes). A second, tiny stack made from the same
file shows that each service sees its own role's secret and no other. Before those (no Docker
needed): the image's entrypoint unpacks a secret archive into a private folder. The stack file
itself: tests/unit/test_stack_file.py.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml

from orchestrator.commands.deploy.stack import main
from orchestrator.record import recording
from swarm.analysis.trajectory import Trajectory
from swarm.security.credentials import files_of
from tests.support import REPO, assert_same, reference_of
from tests.support.docker import docker, engine_turn, say

ROLES = ["router", "orchestrator", "leader", "follower-1", "follower-2", "follower-3"]
CREDENTIALS = ["router", "orchestrator", "agent-0", "agent-1", "agent-2", "agent-3"]


def test_the_entrypoint_unpacks_a_secret_archive_into_a_private_folder(tmp_path):
    """What a service does with its secret (docker/entrypoint.sh, here on the host, as root-less
    as the host allows): the archive becomes a folder of 0600 files that SWARM_CREDENTIALS names."""
    assert main(["--agents", "3", "--run", "p1", "--out", str(tmp_path / "s")]) == 0
    archive = tmp_path / "s" / "secrets" / "agent-2.tar"
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NETEM_", "SWARM_"))}
    env.update(SWARM_RUN_AS="root", SWARM_CREDENTIALS=str(archive))
    show = (
        "import json, os; d = os.environ['SWARM_CREDENTIALS']; "
        "print(json.dumps([d, oct(os.stat(d).st_mode & 0o777), sorted(os.listdir(d))]))"
    )
    done = subprocess.run(
        ["bash", str(REPO / "docker" / "entrypoint.sh"), sys.executable, "-c", show],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr
    folder, mode, names = json.loads(done.stdout)
    assert folder != str(archive) and mode == "0o700" and names == sorted(files_of("agent-2"))
    env["SWARM_CREDENTIALS"] = str(tmp_path / "s" / "scenario.toml")  # a file, but no archive
    bad = subprocess.run(
        ["bash", str(REPO / "docker" / "entrypoint.sh"), "true"], env=env, capture_output=True, text=True, timeout=60
    )
    assert bad.returncode == 78 and "is not a credentials archive" in bad.stderr


# ---- on a real swarm --------------------------------------------------------------------------------

TERMINAL = ("Complete", "Failed", "Rejected", "Shutdown", "Orphaned")


@pytest.fixture(scope="module")
def swarm_manager(docker_image: str) -> Iterator[str]:
    """This engine as a manager of a swarm: a single-node swarm is initialised when the engine is in
    none (and left again at the end, only then), the engine held for the module against other test
    sessions (:func:`tests.support.docker.engine_turn`). Yields the image."""
    with engine_turn("stack tests"):
        yield from _swarm_manager(docker_image)


def _swarm_manager(docker_image: str) -> Iterator[str]:
    state = docker(["info", "--format", "{{.Swarm.LocalNodeState}} {{.Swarm.ControlAvailable}}"], 60)
    initialised = False
    if state.stdout.split() == ["inactive", "false"]:
        init = docker(["swarm", "init", "--advertise-addr", "127.0.0.1"], 120)
        if init.returncode != 0:
            pytest.skip(f"cannot initialise a swarm here: {init.stderr.strip()[-300:]}")
        initialised = True
        say("initialised a single-node swarm (docker swarm init --advertise-addr 127.0.0.1)")
    elif state.stdout.split() != ["active", "true"]:
        pytest.skip(f"this engine is in a swarm it does not manage ({state.stdout.strip()})")
    try:
        yield docker_image
    finally:
        if initialised:
            left = docker(["swarm", "leave", "--force"], 120)
            assert left.returncode == 0, left.stderr


class StackRun:
    """One stack of a test: generated, deployed, watched through its tasks' states, removed."""

    def __init__(self, folder: Path, name: str) -> None:
        self.folder, self.name = folder, name
        self.file = folder / "stack.yaml"

    def deploy(self, file: Path | None = None) -> None:
        done = docker(["stack", "deploy", "--resolve-image", "never", "-c", str(file or self.file), self.name], 180)
        assert done.returncode == 0, done.stderr

    def tasks(self) -> dict[str, tuple[str, str]]:
        """Each service's task: its current state (Running, Complete, Failed, ...) and error text."""
        fmt = "{{.Name}}\t{{.CurrentState}}\t{{.Error}}"
        done = docker(["stack", "ps", self.name, "--no-trunc", "--format", fmt], 60)
        assert done.returncode == 0, done.stderr
        out = {}
        for line in done.stdout.splitlines():
            task, state, error = [*line.split("\t"), ""][:3]
            out[task.removeprefix(f"{self.name}_").rsplit(".", 1)[0]] = (state.split(" ")[0], error)
        return out

    def wait_until_every_task_ended(self, services: list[str], timeout: float) -> dict[str, tuple[str, str]]:
        """Poll the tasks' states until every service's task is in a final state (the roles end by
        themselves: nothing here stops them)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            tasks = self.tasks()
            if set(tasks) >= set(services) and all(tasks[s][0] in TERMINAL for s in services):
                return tasks
            time.sleep(1.0)
        raise AssertionError(f"stack {self.name}: not every task ended within {timeout:g} s: {self.tasks()}")

    def logs(self, service: str) -> str:
        done = docker(["service", "logs", "--raw", "--no-trunc", f"{self.name}_{service}"], 60)
        return done.stdout + done.stderr

    def leftovers(self) -> dict[str, list[str]]:
        label = f"label=com.docker.stack.namespace={self.name}"
        kinds = {"container": ["-a"], "network": [], "secret": [], "config": [], "volume": []}
        return {
            kind: docker([kind, "ls", "-q", *extra, "--filter", label], 60).stdout.split()
            for kind, extra in kinds.items()
        }

    def remove(self) -> None:
        """``docker stack rm``, then wait until the engine holds nothing of the stack (containers go
        asynchronously) and assert it; the volumes its containers had mounted are gone too."""
        ids = self.leftovers()["container"]
        mounted = docker(["inspect", "--format", "{{range .Mounts}}{{.Name}} {{end}}", *ids], 60) if ids else None
        volumes = mounted.stdout.split() if mounted else []
        docker(["stack", "rm", self.name], 120)
        deadline = time.monotonic() + 120
        while any(self.leftovers().values()) and time.monotonic() < deadline:
            time.sleep(0.5)
        left = {kind: ids for kind, ids in self.leftovers().items() if ids}
        left |= {"mounted volume": [v for v in volumes if docker(["volume", "inspect", v], 60).returncode == 0]}
        assert left == {"mounted volume": []}, f"docker stack rm {self.name} left behind: {left}"


@pytest.mark.docker
@pytest.mark.timeout(900)
def test_the_paper_on_a_swarm_matches_the_paper_and_reference_to_the_bit(swarm_manager, tmp_path):
    name = f"swarmstack{os.getpid()}"
    run = StackRun(tmp_path / "stack", name)
    args = ["--agents", "3", "--topology", "paper", "--run", name, "--image", swarm_manager, "--out", str(run.folder)]
    args += ["--hang-timeout", "30"]  # a machine loaded by other work may pause a container for seconds
    assert main(args) == 0
    t0 = time.monotonic()
    try:
        run.deploy()
        tasks = run.wait_until_every_task_ended(ROLES, 600)
        wall = time.monotonic() - t0
        failed = {s: t for s, t in tasks.items() if t[0] != "Complete"}
        assert not failed, f"tasks {tasks}; the logs of {list(failed)}:\n" + "\n".join(
            f"--- {s}:\n{run.logs(s)[-3000:]}" for s in failed
        )
    finally:
        run.remove()
    outputs = run.folder / "outputs"
    doc = json.loads((outputs / "metrics.json").read_text())
    assert doc["outcome"] == "ok" and doc["clock"] == "lockstep" and doc["n_steps"] == 10000
    assert doc["security"] == "mtls+usrpwd+acl" and doc["rejected"] == []
    assert doc["recorded_states"] == dict.fromkeys(map(str, range(4)), 10000)
    for i, f in doc["followers"].items():
        assert f["position"]["settle_time"] <= 0.8, (i, f["position"])  # inside +-0.05 by 0.8 s
        assert f["ex"]["steady_max"] <= 0.03 and f["ey"]["steady_max"] <= 0.03, (i, f["ex"], f["ey"])
        assert f["consensus_reached"], i
    assert_same(Trajectory.from_csv(outputs / "trajectories.csv"), reference_of(outputs))
    assert recording.is_finished(outputs / "run.mcap") and list(outputs.glob("figures/*.png"))
    say(
        f"stack {name}: the paper on a single-node swarm in {wall:.0f} s wall (deploy to the last task's end), "
        f"{doc['steps_per_s']:,.0f} steps/s; worst settle "
        f"{max(f['position']['settle_time'] for f in doc['followers'].values()):.3f} s"
    )


@pytest.mark.docker
@pytest.mark.timeout(600)
def test_the_realtime_clock_runs_on_a_swarm_and_reports_its_deadlines(swarm_manager, tmp_path):
    """The realtime clock in a stack, at half speed (run.rtf = 0.5, as the realtime tests of ``up``), with
    the longer lease of loaded nodes: every agent's task ends by itself with status 0 and every step is
    recorded; the orchestrator judges the run by its deadlines (ok, or invalid with exit 4 when this
    loaded machine made an agent late on more than 1 % of its steps) and reports them per agent."""
    name = f"swarmrt{os.getpid()}"
    run = StackRun(tmp_path / "stack", name)
    args = ["--agents", "3", "--topology", "paper", "--run", name, "--image", swarm_manager, "--out", str(run.folder)]
    args += ["--clock", "realtime", "--duration", "2", "--set", "run.rtf=0.5", "--lease-ms", "5000"]
    assert main([*args, "--hang-timeout", "30"]) == 0
    try:
        run.deploy()
        tasks = run.wait_until_every_task_ended(ROLES, 300)
        failed = {s: t for s, t in tasks.items() if t[0] != "Complete" and s != "orchestrator"}
        assert not failed, f"tasks {tasks}; the logs of {list(failed)}:\n" + "\n".join(
            f"--- {s}:\n{run.logs(s)[-3000:]}" for s in failed
        )
        orchestrator_log = run.logs("orchestrator")
    finally:
        run.remove()
    doc = json.loads((run.folder / "outputs" / "metrics.json").read_text())
    assert doc["clock"] == "realtime" and doc["n_steps"] == 2000, doc.get("clock")
    assert doc["recorded_states"] == dict.fromkeys(map(str, range(4)), 2000)
    assert set(doc["deadline_misses"]) == set(map(str, range(4))), doc["deadline_misses"]
    expected_state = {"ok": "Complete", "invalid": "Failed"}
    assert tasks["orchestrator"][0] == expected_state[doc["outcome"]], (tasks, orchestrator_log[-3000:])
    say(f"stack {name}: realtime at rtf 0.5, outcome {doc['outcome']}, deadline misses {doc['deadline_misses']}")


@pytest.mark.docker
@pytest.mark.timeout(300)
def test_each_service_sees_its_own_secret_and_no_other(swarm_manager, tmp_path):
    """The generated stack with every command replaced by a look at /run/secrets (and a checksum of
    what is there): each service holds exactly its own role's archive, as the generator wrote it."""
    name = f"swarmsecrets{os.getpid()}"
    run = StackRun(tmp_path / "stack", name)
    assert main(["--agents", "3", "--run", name, "--image", swarm_manager, "--out", str(run.folder)]) == 0
    doc = yaml.safe_load(run.file.read_text())
    for svc in doc["services"].values():
        # $$: docker stack deploy interpolates ${...} and $NAME like compose does.
        svc["entrypoint"] = ["sh", "-c", 'cd /run/secrets && for f in *; do echo "$$f $$(sha256sum < $$f)"; done']
        svc.pop("command")
    probe = run.folder / "probe.yaml"
    probe.write_text(yaml.safe_dump(doc))
    try:
        run.deploy(probe)
        tasks = run.wait_until_every_task_ended(ROLES, 180)
        assert all(state == "Complete" for state, _ in tasks.values()), tasks
        seen = {service: run.logs(service).split() for service in ROLES}
    finally:
        run.remove()
    for service, credential in zip(ROLES, CREDENTIALS, strict=True):
        archive = run.folder / "secrets" / f"{credential}.tar"
        digest = hashlib.sha256(archive.read_bytes()).hexdigest()
        assert seen[service] == [credential, digest, "-"], (service, seen[service])
