"""The stack file for Docker Swarm mode (issue 15), without Docker: one task per role reached by DNS
round robin that ends by itself, the scenario as a config, one secret per role mounted only into its
service, placement; the folder ``python -m orchestrator stack`` writes (each role's archive holds
its own credentials and nothing else) and its one-line errors. The real swarm: tests/e2e/test_stack.py.
"""

from __future__ import annotations

import re
import tarfile

import pytest
import yaml

from orchestrator.commands.deploy.stack import main
from orchestrator.containers import stack
from orchestrator.containers.roles import ContainerError
from orchestrator.containers.stack import StackOptions
from swarm.security.credentials import files_of
from tests.support import REPO

ROLES = ["router", "orchestrator", "leader", "follower-1", "follower-2", "follower-3"]
CREDENTIALS = ["router", "orchestrator", "agent-0", "agent-1", "agent-2", "agent-3"]


def _doc(text: str) -> dict:
    return yaml.safe_load(text)


def test_every_role_is_one_task_reached_by_dns_that_ends_by_itself():
    doc = _doc(stack.generate(3, StackOptions("r1", image="img")))
    assert doc["version"] == "3.8" and list(doc["services"]) == ROLES
    assert doc["networks"] == {"swarm": {"driver": "overlay", "attachable": True}}
    assert doc["configs"] == {"scenario": {"file": "./scenario.toml"}}
    for name, svc in doc["services"].items():
        deploy = svc["deploy"]
        assert (deploy["replicas"], deploy["endpoint_mode"], deploy["restart_policy"]) == (
            1,
            "dnsrr",
            {"condition": "none"},
        ), name
        assert svc["image"] == "img" and svc["networks"] == ["swarm"] and "cap_add" not in svc, name
        assert svc["configs"] == [{"source": "scenario", "target": "/scenario/scenario.toml", "mode": 0o444}]
        assert "build" not in svc and "depends_on" not in svc and "ports" not in svc, name
    orchestrator = doc["services"]["orchestrator"]["command"]
    assert orchestrator[orchestrator.index("--join") :][:4] == ["--join", "--no-record", "--record", "/data/run.mcap"]
    assert "tls/router:7447" in orchestrator and "--insecure" not in orchestrator
    assert "--hang-timeout" not in orchestrator  # up's default unless asked for
    doc = _doc(stack.generate(3, StackOptions("r1", hang_timeout_s=30)))
    assert doc["services"]["orchestrator"]["command"][-2:] == ["--hang-timeout", "30"]


def test_a_longer_lease_reaches_every_role_and_only_when_asked():
    doc = _doc(stack.generate(3, StackOptions("r1")))
    assert not any("SWARM_LEASE_MS" in svc["environment"] for svc in doc["services"].values())
    doc = _doc(stack.generate(3, StackOptions("r1", lease_ms=10_000)))
    assert {name: svc["environment"]["SWARM_LEASE_MS"] for name, svc in doc["services"].items()} == dict.fromkeys(
        ROLES, "10000"
    )


def test_each_role_gets_its_own_secret_and_only_the_outputs_are_mounted():
    doc = _doc(stack.generate(3, StackOptions("r1")))
    assert doc["secrets"] == {c: {"file": f"./secrets/{c}.tar"} for c in CREDENTIALS}
    for name, credential in zip(ROLES, CREDENTIALS, strict=True):
        svc = doc["services"][name]
        assert svc["secrets"] == [{"source": credential, "target": credential, "mode": 0o400}], name
        assert svc["environment"]["SWARM_CREDENTIALS"] == f"/run/secrets/{credential}", name
    mounts = {name: svc.get("volumes") for name, svc in doc["services"].items()}
    assert mounts == {"router": ["./outputs:/data"], "orchestrator": ["./outputs:/data"]} | dict.fromkeys(
        ROLES[2:], None
    )
    text = stack.generate(3, StackOptions("r1", secure=False))
    assert "secrets" not in _doc(text) and "tls/" not in text and "SWARM_CREDENTIALS" not in text
    assert "--insecure" in _doc(text)["services"]["orchestrator"]["command"]


def test_placement_pins_the_outputs_to_home_and_agents_where_asked():
    doc = _doc(stack.generate(3, StackOptions("r1")))
    where = {name: svc["deploy"].get("placement") for name, svc in doc["services"].items()}
    assert where == {
        "router": {"constraints": ["node.role == manager"]},
        "orchestrator": {"constraints": ["node.role == manager"]},
    } | dict.fromkeys(ROLES[2:], None)  # the agents: wherever the scheduler spreads them
    placement = stack.parse_place(["home=nodea", "2=node-b", "3=node.labels.site == lab"], 4)
    doc = _doc(stack.generate(3, StackOptions("r1", placement=placement)))
    where = {name: svc["deploy"].get("placement") for name, svc in doc["services"].items()}
    assert where == {
        "router": {"constraints": ["node.hostname == nodea"]},
        "orchestrator": {"constraints": ["node.hostname == nodea"]},
        "leader": None,
        "follower-1": None,
        "follower-2": {"constraints": ["node.hostname == node-b"]},
        "follower-3": {"constraints": ["node.labels.site == lab"]},
    }


@pytest.mark.parametrize(
    ("place", "message"),
    [
        ("4=node-b", r"'4' is not an agent id of this swarm \(0..3\)"),
        ("leader=node-b", r"'leader' is not an agent id"),
        ("2", "expected AGENT=NODE or home=NODE"),
        ("2=node b", "is neither a node's hostname nor a constraint"),
    ],
)
def test_bad_placement_is_one_clear_line(place, message, tmp_path, capsys):
    assert main(["--place", place, "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --place ") and len(err.strip().splitlines()) == 1
    assert re.search(message, err), err
    assert not (tmp_path / "s").exists()


def test_the_command_writes_the_stack_folder_with_one_archive_per_role(tmp_path, capsys):
    folder = tmp_path / "paper"
    assert main(["--agents", "3", "--topology", "paper", "--run", "p1", "--out", str(folder)]) == 0
    printed = capsys.readouterr().out
    assert f"docker stack deploy --resolve-image never -c {folder / 'stack.yaml'} p1" in printed
    assert "docker save swarm | ssh NODE docker load" in printed
    assert sorted(p.name for p in folder.iterdir()) == ["outputs", "scenario.toml", "secrets", "stack.yaml"]
    assert (folder / "secrets").stat().st_mode & 0o777 == 0o700
    assert sorted(p.name for p in (folder / "secrets").iterdir()) == sorted(f"{c}.tar" for c in CREDENTIALS)
    for credential in CREDENTIALS:
        archive = folder / "secrets" / f"{credential}.tar"
        assert archive.stat().st_mode & 0o777 == 0o600
        with tarfile.open(archive) as tar:
            members = tar.getmembers()
        assert sorted(m.name for m in members) == sorted(files_of(credential)), credential
        assert all(m.isfile() and m.mode == 0o600 and "/" not in m.name for m in members)
    from swarm.scenario import load

    scenario = load(folder / "scenario.toml")
    assert (len(scenario.agents), scenario.clock) == (4, "lockstep")


def test_in_container_netem_and_a_file_as_out_are_refused(tmp_path, capsys):
    scenario = tmp_path / "s.toml"
    scenario.write_text((REPO / "scenarios" / "paper.toml").read_text() + '\n[docker.netem]\ndelay = "30ms"\n')
    assert main(["--scenario", str(scenario), "--out", str(tmp_path / "s")]) == 2
    assert capsys.readouterr().err.startswith("error: scenario: docker.netem: in-container netem is unavailable")
    assert main(["--out", str(tmp_path / "stack.yaml")]) == 2
    assert "give the stack's folder" in capsys.readouterr().err
    assert not (tmp_path / "s").exists() and not (tmp_path / "stack.yaml").exists()
    with pytest.raises(ContainerError, match="run id"):
        stack.generate(3, StackOptions("no spaces"))
    assert main(["--hang-timeout", "0", "--out", str(tmp_path / "s")]) == 2
    assert "hang timeout must be a positive number of seconds, got 0.0" in capsys.readouterr().err
    assert main(["--lease-ms", "0", "--out", str(tmp_path / "s")]) == 2
    assert "lease must be a positive number of milliseconds, got 0" in capsys.readouterr().err
