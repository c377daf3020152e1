"""The bench's HELICS federation (orchestrator.measure.helics_swarm) does the swarm's maths: real HELICS
federates in processes of their own, a real broker, real FMUs; the trajectory is the reference's, bit
for bit, so its speed is a fair yardstick for the Zenoh swarm's."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import orchestrator
from orchestrator.conduct import reference
from orchestrator.measure import helics_swarm
from swarm.scenario.model import Scenario
from tests.support import pgrep

pytest.importorskip("helics")


def _scenario(**overrides: object) -> Scenario:
    return orchestrator.load("paper", **overrides)


def _federates_left(workdir: Path) -> list[int]:
    return pgrep(f"helics_federate .*{workdir}")


@pytest.mark.slow
def test_the_helics_federation_reproduces_the_reference_over_a_switch(tmp_path: Path) -> None:
    sc = _scenario(duration=1.0)  # the paper's graphs switch every 0.8 s
    res = helics_swarm.run(sc, tmp_path)
    ref = reference.run(sc).trajectory
    assert sorted(res.z) == [0, 1, 2, 3]
    for agent, z in res.z.items():
        assert z.shape == (sc.n_steps, ref.z[agent].shape[1])
        assert np.array_equal(z, ref.z[agent][: sc.n_steps]), f"agent {agent} differs from the reference"
    assert len(set(ref.sigma[: sc.n_steps])) > 1  # the run crossed a switch
    assert res.steps_per_s > 0 and res.cpu_us > 0
    assert _federates_left(tmp_path) == []


@pytest.mark.parametrize("impairment", [{"delay": "20ms"}, {"loss": "0.1"}])
def test_an_impaired_scenario_is_refused_by_name(impairment: dict[str, str], tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="ideal links and a fixed schedule only"):
        helics_swarm.run(_scenario(duration=0.1, **impairment), tmp_path)
