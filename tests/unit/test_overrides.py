"""``--set`` settings and ``extends``: typed values, key paths, chains of files, one-line errors."""

from __future__ import annotations

from pathlib import Path

import pytest

import orchestrator
from swarm.scenario import overrides
from swarm.scenario.model import ScenarioError, load


@pytest.mark.parametrize(
    ("text", "key", "value"),
    [
        ("controller.alpha=3", "controller.alpha", 3),
        ("controller.alpha = 0.5", "controller.alpha", 0.5),
        ("run.on_agent_loss=continue", "run.on_agent_loss", "continue"),
        ('run.on_agent_loss="continue"', "run.on_agent_loss", "continue"),
        ("network.radio.enabled=true", "network.radio.enabled", True),
        ("followers[0].initial=[1, 0, 0, 0]", "followers[0].initial", [1, 0, 0, 0]),
    ],
)
def test_a_setting_is_typed_as_toml_reads_it(text: str, key: str, value: object) -> None:
    assert overrides.parse_setting(text) == (key, value)


@pytest.mark.parametrize("text", ["controller.alpha", "=3", "controller..alpha=3", "followers[x].initial=1"])
def test_a_malformed_setting_is_one_line_naming_it(text: str) -> None:
    with pytest.raises(ScenarioError, match=r"^--set "):
        overrides.apply_settings({"controller": {}}, [overrides.parse_setting(text)])


def test_settings_reach_nested_tables_and_array_elements() -> None:
    table = {"controller": {"kind": "smc"}, "followers": [{"initial": [0]}, {"initial": [1]}]}
    out = overrides.apply_settings(table, [("controller.alpha", 3), ("followers[1].initial", [5])])
    assert out["controller"] == {"kind": "smc", "alpha": 3} and out["followers"][1]["initial"] == [5]
    assert table["controller"] == {"kind": "smc"}  # a copy: the original is untouched
    with pytest.raises(ScenarioError, match=r"--set followers\[7\]\.initial: followers has no element \[7\]"):
        overrides.apply_settings(table, [("followers[7].initial", [1])])
    with pytest.raises(ScenarioError, match="controller.kind is a value, not a table"):
        overrides.apply_settings(table, [("controller.kind.x", 1)])


def test_load_applies_settings_and_names_the_culprit() -> None:
    sc = orchestrator.load("paper", set={"controller.alpha": 3, "run.on_agent_loss": "continue"}, duration=0.5)
    assert sc.raw["controller"]["alpha"] == 3 and sc.raw["run"]["on_agent_loss"] == "continue"
    assert sc.duration == 0.5
    with pytest.raises(ScenarioError) as bad_key:
        orchestrator.load("paper", set={"controller.alfa": 3})
    assert str(bad_key.value).startswith("--set controller.alfa=3: ") and "\n" not in str(bad_key.value)
    with pytest.raises(ScenarioError, match=r"^--set run.on_agent_loss=nowhere: "):
        orchestrator.load("paper", set={"run.on_agent_loss": "nowhere"})
    with pytest.raises(TypeError, match="unknown override 'durations'"):
        orchestrator.load("paper", durations=1.0)


def test_a_scenario_extends_another_and_overrides_it(tmp_path: Path) -> None:
    (tmp_path / "short.toml").write_text('extends = "paper.toml"\n[run]\nduration = 1.5\n')
    (tmp_path / "shorter.toml").write_text('extends = "short.toml"\n[controller]\nalpha = 2.5\n')
    paper, sc = load(overrides.builtin_dir() / "paper.toml"), load(tmp_path / "shorter.toml")
    assert sc.duration == 1.5 and sc.raw["controller"]["alpha"] == 2.5
    assert sc.h == paper.h and len(sc.agents) == len(paper.agents) and sc.raw["leader"] == paper.raw["leader"]
    assert "extends" not in sc.raw
    via_api = orchestrator.load(tmp_path / "shorter.toml", set={"run.duration": 0.5})
    assert via_api.duration == 0.5


def test_extends_keeps_each_files_relative_paths(tmp_path: Path) -> None:
    base = tmp_path / "base"
    base.mkdir()
    (base / "ctrl.py").write_text("")
    (base / "base.toml").write_text('extends = "paper.toml"\n[controller]\nkind = "ctrl.py:Mine"\n')
    (tmp_path / "child.toml").write_text('extends = "base/base.toml"\n')
    table = overrides.extended(
        tmp_path / "child.toml", lambda p: __import__("tomllib").loads(p.read_text()), _anchor, _merge
    )
    assert table["controller"]["kind"] == f"{base / 'ctrl.py'}:Mine"


def test_extends_errors_name_the_file(tmp_path: Path) -> None:
    (tmp_path / "a.toml").write_text('extends = "b.toml"\n')
    (tmp_path / "b.toml").write_text('extends = "a.toml"\n')
    with pytest.raises(ScenarioError, match=r"extends: a cycle \(a.toml -> b.toml -> a.toml\)"):
        load(tmp_path / "a.toml")
    (tmp_path / "c.toml").write_text('extends = "nowhere.toml"\n')
    with pytest.raises(ScenarioError, match=r"^c.toml: extends: 'nowhere.toml' not found"):
        load(tmp_path / "c.toml")
    (tmp_path / "d.toml").write_text("extends = 3\n")
    with pytest.raises(ScenarioError, match=r"^d.toml: extends: must be the name of a scenario file"):
        load(tmp_path / "d.toml")


def _anchor(table: dict, folder: Path) -> dict:
    from swarm.scenario.paths import anchor

    return anchor(table, folder)


def _merge(base: dict, over: dict) -> dict:
    from swarm.scenario.model import merge_tables

    return merge_tables(base, over)
