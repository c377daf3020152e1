"""Validation against theory: the emulator's critical delay vs Olfati-Saber & Murray's tau*.

The study scenario (scenarios/delay-study.toml): three single-integrator FMUs on an undirected path,
every follower pinned to a leader at rest, linear consensus with gain 4 (lambda(g L1) = 4, 8, 16,
tau* = pi / 32 = 98.17 ms), h = 1 ms, 4 s runs.
"""

import json
import math

import numpy as np
import pytest

from orchestrator.commands.study import sweep
from orchestrator.conduct import reference
from orchestrator.launch.scenario_choice import scenario_dir
from orchestrator.study import theory
from swarm.scenario.model import load

STUDY = scenario_dir() / "delay-study.toml"


@pytest.fixture(scope="module")
def study():
    return load(STUDY)


def run_with(scenario, delay, self_delay):
    return reference.run(scenario.with_overrides(network={"delay": delay, "self_delay": self_delay})).trajectory


def test_prediction_of_the_study_scenario(study):
    p = theory.predict(study)
    np.testing.assert_allclose(p.eigenvalues, [4.0, 8.0, 16.0])
    assert p.tau_star == pytest.approx(math.pi / 32)
    assert p.d_star == 97 and p.tau_discrete == pytest.approx((0.097, 0.098))
    assert theory.neighbour_only_positive(study)


@pytest.mark.parametrize("a", [0.016, 0.05, 0.3, 1.5])
def test_levin_may_bound_against_the_characteristic_roots(a):
    """x_{k+1} = x_k - a x_{k-d}: stable at d*, unstable at d*+1 (roots of z^(d+1) - z^d + a)."""
    d = theory.discrete_critical_steps(np.array([a]), 1.0)

    def spectral_radius(d):
        coeffs = np.zeros(d + 2)  # z^(d+1) - z^d + a (for d = 0: z - 1 + a)
        coeffs[0] = 1.0
        coeffs[1] -= 1.0
        coeffs[-1] += a
        return np.abs(np.roots(coeffs)).max()

    assert spectral_radius(d) < 1.0 < spectral_radius(d + 1)


def test_theory_refuses_what_it_does_not_cover(study):
    paper = load(scenario_dir() / "paper.toml")
    with pytest.raises(theory.TheoryError, match="linear protocol"):
        theory.predict(paper)
    with pytest.raises(theory.TheoryError, match="single integrators"):
        theory.predict(paper.with_overrides(controller="linear"))


def test_growth_rate_separates_the_two_sides_of_the_bound(study):
    """One step either side of the grid's exact bound: decaying, then growing."""
    below, above = run_with(study, 0.097, 0.097), run_with(study, 0.098, 0.098)
    assert theory.error_growth_rate(below) < 0 < theory.error_growth_rate(above)
    assert theory.decaying(below) and not theory.decaying(above)


@pytest.mark.slow
def test_critical_delay_found_by_bisection_matches_tau_star(tmp_path, study):
    """sweep --critical bisects the uniform delay between 50 and 150 ms in 2 parallel workers."""
    out = tmp_path / "study"
    code = sweep.main(
        [
            "--scenario",
            str(STUDY),
            "--delay",
            "50ms,150ms",
            "--critical",
            "--jobs",
            "2",
            "--out",
            str(out),
            "--no-plots",
        ]
    )
    assert code == 0
    doc = json.loads((out / "critical.json").read_text())
    assert doc["criterion"] == "decay" and doc["uniform_delay"] is True
    (found,) = doc["groups"]
    tau_star = theory.predict(study).tau_star
    assert found["outcome"] == "found"
    assert (found["last_consensus_ms"], found["first_lost_ms"]) == (97, 98)  # the grid's exact bound
    assert found["tau_star_ms"] == pytest.approx(tau_star * 1e3)
    assert abs(found["critical_ms"] / 1e3 - tau_star) / tau_star < 0.02
    assert abs(found["relative_error"]) < 0.02


@pytest.mark.slow
def test_neighbour_only_delay_keeps_consensus_far_beyond_tau_star(study):
    """At 3 tau*: delayed own measurement -> growth; undelayed own measurement -> decay."""
    tau = 3 * round(theory.predict(study).tau_star, 3)
    uniform, neighbour_only = run_with(study, tau, tau), run_with(study, tau, 0.0)
    assert theory.error_growth_rate(uniform) > 0.5
    assert theory.error_growth_rate(neighbour_only) < -0.5
    assert theory.error_envelope(neighbour_only)[-1] < 0.01 * theory.error_envelope(neighbour_only)[0]
