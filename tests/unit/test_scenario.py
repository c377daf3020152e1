"""Scenario files: the shipped paper scenario, variants, generated topologies, and bad input."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from orchestrator.launch.scenario_choice import paper_path
from swarm.network import rewiring
from swarm.network.graphs import GENERATED_TOPOLOGIES
from swarm.scenario.generate import generated
from swarm.scenario.model import ScenarioError, load

PAPER = tomllib.loads(paper_path().read_text())


def test_paper_scenario_has_section_6_data() -> None:
    sc = load(paper_path())
    assert sc.h == 1e-3 and sc.duration == 10.0 and sc.n_followers == 3
    assert [g.name for g in sc.graphs] == ["G1", "G2", "G3", "G4"]
    l1, l2 = sc.graphs[0].blocks()
    assert np.array_equal(l1, [[3, -1, -1], [-1, 2, -1], [-1, -1, 2]]) and np.array_equal(l2, [-1, 0, 0])
    assert sc.schedule.switch_steps(sc.n_steps)[:3] == [800, 1600, 2400]
    assert sc.leader.initial == (6.0, 1.0, 1.0, 0.5 * math.pi)
    assert sc.followers[1].initial == (5.0, 2.5, 0.85, 0.15 * math.pi)
    d3 = sc.followers[2].disturbance
    assert [s.sines[0].amp for s in d3] == [0.22, 0.22, 0.7, 0.9]
    p = sc.controller.params
    assert p["alpha"] == 2.0 and p["beta"] == 0.5 and p["eta"] == [8.0, 8.0]
    assert p["C"] == [[10.0, 0.0, 1.0, 0.0], [0.0, 8.0, 0.0, 1.0]]


def test_variants_formation_and_pt30() -> None:
    form = load(paper_path(), ["formation"])
    assert [f.offset for f in form.followers] == [(3.0, 3.0, 0.0, 0.0), (0.0, 4.24, 0.0, 0.0), (-3.0, 3.0, 0.0, 0.0)]
    assert form.followers[0].disturbance == load(paper_path()).followers[0].disturbance
    pt = load(paper_path(), ["pt30"])
    assert pt.controller.kind == "pt30" and all(f.plant.name == "double-integrator" for f in pt.followers)
    with pytest.raises(ScenarioError, match="variants.nope: no such variant"):
        load(paper_path(), ["nope"])


@pytest.mark.parametrize("kind", GENERATED_TOPOLOGIES)
@pytest.mark.parametrize("n", [1, 3, 10, 30])
def test_generated_topologies_are_valid_for_any_n(kind: str, n: int, tmp_path: Path) -> None:
    path = tmp_path / "g.toml"
    path.write_text(tomli_w.dumps(generated(PAPER, kind, n, seed=5)))
    sc = load(path)
    assert sc.n_followers == n and all(g.has_spanning_tree() for g in sc.graphs)
    assert len(rewiring.plan(sc).rewires) >= 2 or len(sc.graphs) == 1


def _write(tmp_path: Path, table: dict) -> Path:
    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(table))
    return path


def _bad(tmp_path: Path, edit) -> str:  # noqa: ANN001
    table = tomllib.loads(paper_path().read_text())
    edit(table)
    with pytest.raises(ScenarioError) as info:
        load(_write(tmp_path, table))
    message = str(info.value)
    assert "\n" not in message and message.startswith("bad.toml: ")
    return message


def test_missing_field(tmp_path: Path) -> None:
    msg = _bad(tmp_path, lambda t: t["run"].pop("h"))
    assert msg == "bad.toml: run.h: missing field"


def test_wrong_type(tmp_path: Path) -> None:
    msg = _bad(tmp_path, lambda t: t["run"].__setitem__("duration", "ten"))
    assert msg == "bad.toml: run.duration: must be a number (got 'ten')"


def test_graph_without_spanning_tree(tmp_path: Path) -> None:
    def cut(t: dict) -> None:
        t["graphs"][2] = {"name": "G3", "L1": [[1, 0, 0], [0, 1, -1], [0, -1, 1]], "L2": [-1, 0, 0]}

    msg = _bad(tmp_path, cut)
    assert "graph G3 has no spanning tree rooted at the leader (Assumption 6)" in msg and "[2, 3]" in msg


def test_non_square_laplacian(tmp_path: Path) -> None:
    msg = _bad(tmp_path, lambda t: t["graphs"][0].__setitem__("L1", [[3, -1, -1], [-1, 2, -1]]))
    assert msg.startswith("bad.toml: graphs[0].L1: Laplacian block must be square, got 2x3")


def test_nan_in_initial_state(tmp_path: Path) -> None:
    msg = _bad(tmp_path, lambda t: t["followers"][1]["initial"].__setitem__(2, float("nan")))
    assert msg == "bad.toml: followers[1].initial[2]: must be finite (got nan)"


def test_unknown_controller(tmp_path: Path) -> None:
    msg = _bad(tmp_path, lambda t: t["controller"].__setitem__("kind", "pid"))
    assert msg.startswith("bad.toml: controller.kind: unknown controller; known: linear, pt30, smc, smc-sat")
    assert "(got 'pid')" in msg


def test_laplacian_row_sum_and_unknown_graph_in_schedule(tmp_path: Path) -> None:
    msg = _bad(tmp_path, lambda t: t["graphs"][1].__setitem__("L2", [-1, 0, 0]))
    assert "row 3 of [L1 L2] sums to 1" in msg
    msg = _bad(tmp_path, lambda t: t["schedule"].__setitem__("order", ["G1", "G9"]))
    assert msg.startswith("bad.toml: schedule.order[1]: unknown graph")


def test_bad_impairment_and_toml(tmp_path: Path) -> None:
    msg = _bad(tmp_path, lambda t: t["network"].__setitem__("loss", 1.5))
    assert "network.loss must be a probability in [0, 1], got 1.5" in msg
    path = tmp_path / "broken.toml"
    path.write_text("[run\nh = 1")
    with pytest.raises(ScenarioError, match="broken.toml: not valid TOML"):
        load(path)
    with pytest.raises(ScenarioError, match="missing.toml: cannot read the scenario file: No such file"):
        load(tmp_path / "missing.toml")


def test_unknown_top_level_table(tmp_path: Path) -> None:
    msg = _bad(tmp_path, lambda t: t.__setitem__("netwrok", {"delay": 0.02}))
    assert msg.startswith("bad.toml: netwrok: unknown table or key; known: ")
