"""``swarm check``: the paper's design conditions on the paper's own data, and the exact LMI test."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest

from swarm.analysis import conditions
from swarm.analysis.conditions import Finding, format_report, hinf_norm, lmi37, lmi37_matrix
from swarm.network.graphs import from_edges
from swarm.scenario import model as scenario

PI = math.pi


def _sines(*terms):
    return [{"sin": [{"amp": a, "omega": w}]} for a, w in terms]


PAPER = {
    "run": {"name": "paper", "h": 0.001, "duration": 10.0},
    "leader": {"plant": "wmr", "initial": [6.0, 1.0, 1.0, 0.5 * PI]},
    "followers": [
        {"initial": [5.1, 2.5, 1.25, 0.5 * PI], "disturbance": _sines((0.2, 5), (0.2, 5), (0.6, 1), (0.8, 5))},
        {"initial": [5.0, 2.5, 0.85, 0.15 * PI], "disturbance": _sines((0.18, 5), (0.18, 5), (0.5, 2), (0.7, 6))},
        {"initial": [4.9, 2.5, 1.15, 0.3 * PI], "disturbance": _sines((0.22, 5), (0.22, 5), (0.7, 1.5), (0.9, 4))},
    ],
    "graphs": [
        {"name": "G1", "L1": [[3, -1, -1], [-1, 2, -1], [-1, -1, 2]], "L2": [-1, 0, 0]},
        {"name": "G2", "L1": [[2, -1, 0], [-1, 2, -1], [0, -1, 2]], "L2": [-1, 0, -1]},
        {"name": "G3", "L1": [[1, 0, 0], [0, 1, -1], [0, -1, 2]], "L2": [-1, 0, -1]},
        {"name": "G4", "L1": [[2, -1, 0], [-1, 2, -1], [0, -1, 1]], "L2": [-1, 0, 0]},
    ],
    "schedule": {"period": 0.8, "order": ["G1", "G2", "G3", "G4"]},
    "controller": {
        "kind": "smc",
        "alpha": 2.0,
        "beta": 0.5,
        "eta": [8.0, 8.0],
        "C": [[10.0, 0.0, 1.0, 0.0], [0.0, 8.0, 0.0, 1.0]],
        "delta": 0.02,
    },
}


def paper(**controller):
    data = copy.deepcopy(PAPER)
    data["controller"].update(controller)
    return scenario.from_dict(data, "paper-test")


def by_name(findings):
    return {f.name: f for f in findings}


def test_paper_graphs_have_spanning_trees_but_violate_theorem_1_graph_condition():
    found = by_name(conditions.check(paper()))
    expected = {"G1": 2 - math.sqrt(3), "G2": 2 - math.sqrt(2), "G3": (3 - math.sqrt(5)) / 2}
    for g in ("G1", "G2", "G3", "G4"):
        assert found[f"Assumption 6 [{g}]"].ok
        f = found[f"Theorem 1 graph condition [{g}]"]
        assert not f.ok  # lambda_min(L1) < 1/beta = 2 for every graph of section 6
        assert "1/beta = 2" in f.detail
        if g in expected:
            assert f"{expected[g]:.4g}" in f.detail
    lam4 = float(np.linalg.eigvalsh(np.array(PAPER["graphs"][3]["L1"], float)).min())
    assert f"{lam4:.4g}" in found["Theorem 1 graph condition [G4]"].detail


def test_theorem_1_graph_condition_with_a_larger_beta():
    found = by_name(conditions.check(paper(beta=5.0)))  # 1/beta = 0.2
    assert [found[f"Theorem 1 graph condition [G{k}]"].ok for k in (1, 2, 3, 4)] == [True, True, True, False]


def test_graph_findings_on_a_directed_graph_and_a_graph_without_spanning_tree():
    directed = from_edges("D", 2, [(1, 0, 1.0), (2, 1, 3.0)], undirected=False)
    assumption, theorem = conditions._graph_findings(directed, beta=1.0)
    assert assumption.ok
    l1 = np.array([[1.0, 0.0], [-3.0, 3.0]])
    lam = float(np.linalg.eigvalsh(0.5 * (l1 + l1.T)).min())
    assert "symmetric part" in theorem.detail and f"{lam:.4g}" in theorem.detail
    assert theorem.ok == (lam > 1.0)
    cut = from_edges("cut", 2, [(1, 0, 1.0)], undirected=True)
    f = conditions._graph_findings(cut, beta=None)
    assert len(f) == 1 and not f[0].ok and "[2]" in f[0].detail


def test_gain_bound_at_the_initial_states_by_hand():
    found = by_name(conditions.check(paper()))
    # follower 1 in G1: neighbours leader (a=1), followers 2 and 3 (a=1 each), l_11 = 3
    z = [
        np.array([6.0, 1.0, 0.0, 1.0]),
        np.array([5.1, 2.5, 1.25 * math.cos(PI / 2), 1.25]),
        np.array([5.0, 2.5, 0.85 * math.cos(0.15 * PI), 0.85 * math.sin(0.15 * PI)]),
        np.array([4.9, 2.5, 1.15 * math.cos(0.3 * PI), 1.15 * math.sin(0.3 * PI)]),
    ]
    dbar = [0.0, math.hypot(0.2, 0.2, 0.6, 0.8), math.hypot(0.18, 0.18, 0.5, 0.7), math.hypot(0.22, 0.22, 0.7, 0.9)]
    mu_i = 1.0 * (1.0 * np.linalg.norm(z[0]) + 0.0)  # lambda0_bar = 1, lambda0 = 0 (defaults)
    mu_p = 3 * dbar[1] + dbar[2] + dbar[3]
    mu_bar = 1.0 * (3 * np.linalg.norm(z[1]) + np.linalg.norm(z[2]) + np.linalg.norm(z[3]))
    c_norm = np.linalg.norm(np.array(PAPER["controller"]["C"]), 2)
    k_req = 0.5 + (mu_i + mu_p + mu_bar) * c_norm  # eqs. (20)-(21)
    f = found["Theorem 1 gain bound (20)-(21) [G1, follower 1]"]
    assert not f.ok
    assert f"{k_req:.4g}" in f.detail and "initial states" in f.detail
    ok = by_name(conditions.check(paper(gain={"mode": "constant", "k": [1000.0, 1000.0]})))
    assert all(v.ok for n, v in ok.items() if n.startswith("Theorem 1 gain bound"))


def test_gain_bound_with_online_mode_holds_by_construction():
    found = conditions.check(paper(gain={"mode": "online", "mu0": 0.5, "lambda0_bar": 0.0, "lambda0": 0.3}))
    gains = [f for f in found if f.name.startswith("Theorem 1 gain bound")]
    assert len(gains) == 12 and all(f.ok and "online" in f.detail for f in gains)


def test_paper_lmi_37_is_infeasible_and_says_which_delta_would_do():
    f = by_name(conditions.check(paper()))["Theorem 2 LMI (37), delta = 0.02"]
    assert not f.ok
    assert "0.125" in f.detail  # ||(sI + diag(10, 8))^-1||_inf = 1/8
    res = lmi37(np.diag([10.0, 8.0]), 0.02)
    assert res.hurwitz and not res.feasible and res.gain == pytest.approx(0.125, rel=1e-8)


def test_lmi_37_feasible_certificate_is_verified():
    res = lmi37(np.diag([10.0, 8.0]), 0.2)
    assert res.feasible
    p = res.P
    assert np.allclose(p, p.T) and np.linalg.eigvalsh(p).min() > 0
    assert np.linalg.eigvalsh(lmi37_matrix(np.diag([10.0, 8.0]), p, 0.2)).max() < 0
    f = by_name(conditions.check(paper(delta=0.2)))["Theorem 2 LMI (37), delta = 0.2"]
    assert f.ok and "P = " in f.detail


def test_lmi_37_just_above_and_below_the_norm():
    c1 = np.array([[2.0, 1.0], [0.0, 3.0]])
    omegas = np.concatenate(([0.0], np.logspace(-3, 3, 20001)))
    sweep = max(np.linalg.norm(np.linalg.inv(1j * w * np.eye(2) + c1), 2) for w in omegas)
    gain = hinf_norm(-c1, np.eye(2), np.eye(2))
    assert gain == pytest.approx(sweep, rel=1e-6)
    assert lmi37(c1, gain * 1.001).feasible
    assert not lmi37(c1, gain * 0.999).feasible


def test_lmi_37_with_a_resonant_c1_peaks_off_zero_frequency():
    c1 = np.array([[0.2, 5.0], [-5.0, 0.2]])  # -C1 has poles -0.2 +- 5j
    gain = hinf_norm(-c1, np.eye(2), np.eye(2))
    dc = np.linalg.norm(np.linalg.inv(c1), 2)
    assert gain == pytest.approx(1 / 0.2, rel=1e-6) and gain > 10 * dc
    assert lmi37(c1, 1.01 * gain).feasible


def test_lmi_37_non_hurwitz():
    res = lmi37(np.diag([10.0, -1.0]), 100.0)
    assert not res.hurwitz and not res.feasible and res.gain == math.inf
    f = by_name(conditions.check(paper(C=[[10.0, 0.0, 1.0, 0.0], [0.0, -1.0, 0.0, 1.0]])))
    assert "not Hurwitz" in f["Theorem 2 LMI (37), delta = 0.02"].detail


def test_c_g_positive_and_c2_not_identity():
    found = by_name(conditions.check(paper(C=[[10.0, 0.0, 2.0, 0.0], [0.0, 8.0, 0.0, 2.0]])))
    assert found["C g_i > 0 (section 3)"].ok
    lmi = found["Theorem 2 LMI (37), delta = 0.02"]
    assert "C2 != I" in lmi.detail and "0.25" in lmi.detail  # C2^-1 C1 = diag(5, 4)
    bad = by_name(conditions.check(paper(C=[[10.0, 0.0, -1.0, 0.0], [0.0, 8.0, 0.0, 1.0]])))
    assert not bad["C g_i > 0 (section 3)"].ok


def test_other_kinds_only_get_assumption_6():
    found = conditions.check(paper(kind="pt30"))
    assert [f.name for f in found][:4] == [f"Assumption 6 [G{k}]" for k in (1, 2, 3, 4)]
    assert found[-1].ok and "not evaluated" in found[-1].detail


def test_format_report():
    text = format_report([Finding("a", True, "fine"), Finding("longer name", False, "broken")])
    lines = text.splitlines()
    assert lines[0].startswith("ok") and "fine" in lines[0]
    assert lines[1].startswith("FAIL") and "longer name" in lines[1]
    assert lines[-1] == "1 of 2 conditions hold; 1 do not"
    report = format_report(conditions.check(paper()))
    assert "Theorem 2 LMI (37)" in report and report.count("\n") == len(conditions.check(paper()))


def test_the_repository_paper_scenario_if_present():
    path = Path(__file__).resolve().parents[2] / "scenarios" / "paper.toml"
    if not path.exists():
        pytest.skip("scenarios/paper.toml is not in this checkout")
    found = by_name(conditions.check(scenario.load(path)))
    assert all(found[f"Assumption 6 [G{k}]"].ok for k in (1, 2, 3, 4))
    assert not found["Theorem 2 LMI (37), delta = 0.02"].ok
