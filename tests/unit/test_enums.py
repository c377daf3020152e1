"""The named modes and exit codes: ``Clock``, ``LossPolicy`` and ``ExitCode``.

The commands page documents every exit code (the table cannot drift from the enum), and the string
enums travel as the plain strings they stand for: a scenario file's value is read into the enum, and
``metrics.json`` and the compose file write it back as the bare string.
"""

from __future__ import annotations

import json
import re

import pytest
import yaml

from orchestrator.containers.compose import generate
from orchestrator.results.outputs import write_json
from swarm.exit_codes import ExitCode
from swarm.scenario.faults import LossPolicy
from swarm.scenario.model import Clock, ScenarioError, from_dict, read_table
from tests.support import REPO

COMMANDS_PAGE = REPO / "docs" / "reference" / "commands.md"


def test_every_exit_code_is_a_row_of_the_commands_page():
    rows = set(re.findall(r"^\| (\d+) \| `(\w+)` \|", COMMANDS_PAGE.read_text(encoding="utf-8"), re.M))
    assert rows == {(str(int(code)), name) for name, code in ExitCode.__members__.items()}


def test_exit_codes_are_the_documented_numbers():
    assert [int(code) for code in ExitCode] == [0, 1, 2, 3, 4, 130, 143]
    assert ExitCode.AGENT_FAULT is ExitCode.FAULT  # a robot failed mid-run: a fault, not bad input
    assert (str(ExitCode.FAULT), f"{ExitCode.INVALID}", json.dumps(ExitCode.TERMINATED)) == ("3", "4", "143")


@pytest.mark.parametrize(("clock", "loss"), [(Clock.LOCKSTEP, LossPolicy.STOP), (Clock.REALTIME, LossPolicy.CONTINUE)])
def test_modes_round_trip_through_a_scenario_and_metrics_json_as_plain_strings(clock, loss, tmp_path):
    table = read_table(REPO / "scenarios" / "paper.toml")
    table["run"] = {**table["run"], "clock": clock.value, "on_agent_loss": loss.value}
    sc = from_dict(table, "paper.toml")
    assert (type(sc.clock), type(sc.on_agent_loss)) == (Clock, LossPolicy)
    assert (sc.clock, sc.on_agent_loss) == (clock.value, loss.value)
    path = write_json(tmp_path / "metrics.json", {"clock": sc.clock, "on_agent_loss": sc.on_agent_loss})
    assert f'"clock": "{clock}"' in path.read_text(encoding="utf-8")
    assert json.loads(path.read_text(encoding="utf-8")) == {"clock": clock.value, "on_agent_loss": loss.value}


def test_an_unknown_mode_keeps_its_one_line_error():
    table = read_table(REPO / "scenarios" / "paper.toml")
    clock = r"^paper.toml: run.clock: must be 'lockstep' or 'realtime' \(got 'wall'\)$"
    with pytest.raises(ScenarioError, match=clock):
        from_dict({**table, "run": {**table["run"], "clock": "wall"}}, "paper.toml")
    loss = r"^paper.toml: run.on_agent_loss: must be one of 'stop', 'continue' \(got 'ignore'\)$"
    with pytest.raises(ScenarioError, match=loss):
        from_dict({**table, "run": {**table["run"], "on_agent_loss": "ignore"}}, "paper.toml")


def test_the_compose_file_writes_the_clock_as_a_plain_string():
    text = generate("paper.toml", 2, clock=Clock.REALTIME)
    assert "clock realtime." in text and "!!python" not in text
    commands = [svc["command"] for svc in yaml.safe_load(text)["services"].values()]
    clocks = [cmd[cmd.index("--clock") + 1] for cmd in commands if "--clock" in cmd]
    assert clocks and all(type(c) is str and c == "realtime" for c in clocks)
