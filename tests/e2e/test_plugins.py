"""Plug-ins made outside this project: a controller from the user's own file, module or installed package,
and a plant FMU built by another exporter (pythonfmu, from ``examples/plants/wmr_lag.py``).

The FMU is built once per session with ``python -m pythonfmu build``, validated with fmpy, stepped through
the project's FmuPlant against the built-in WMR, and run in a swarm (``up``, real processes) that must
equal the in-process reference bit for bit. The controller comes from a file copied outside the package.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import tomli_w
from fmpy.validation import validate_fmu

from orchestrator.conduct import reference
from plant_fmu import PlantError, resolve_fmu
from plant_fmu.check import check_plant
from plant_fmu.stepper import FmuPlant
from swarm.analysis.trajectory import Trajectory
from swarm.scenario.model import PlantSpec, ScenarioError, load
from tests.support import REPO, assert_same, no_orphans, reference_of, up

WMR_IN = ("ua", "uw", "d1", "d2", "d3", "d4")
WMR_OUT = ("px", "py", "v", "phi")
PD_FILE = REPO / "examples" / "controllers" / "pd_consensus.py"


def _pythonfmu_build(script: Path, dest: Path, *project_files: Path) -> Path:
    done = subprocess.run(
        [sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(dest), *map(str, project_files)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    (fmu,) = dest.glob("*.fmu")
    return fmu


@pytest.fixture(scope="session")
def wmr_lag_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _pythonfmu_build(REPO / "examples" / "plants" / "wmr_lag.py", tmp_path_factory.mktemp("wmr_lag"))


def _plant(fmu: Path | str, **parameters: float) -> dict[str, Any]:
    return {
        "fmu": str(fmu),
        "model": "wmr",
        "control_inputs": ["ua", "uw"],
        "disturbance_inputs": ["d1", "d2", "d3", "d4"],
        "outputs": list(WMR_OUT),
        "initial_parameters": ["px0", "py0", "v0", "phi0"],
        "parameters": parameters,
    }


def _paper(duration: float, **changes: Any) -> dict[str, Any]:
    table = tomllib.loads((REPO / "scenarios" / "paper.toml").read_text())
    table.pop("variants")
    table["run"]["duration"] = duration
    table.update(changes)
    return table


def _write(path: Path, table: dict[str, Any]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(tomli_w.dumps(table))
    return path


# --- the pythonfmu plant --------------------------------------------------------------------------


def test_pythonfmu_plant_is_valid_fmi2_cosimulation(wmr_lag_fmu: Path) -> None:
    text = zipfile.ZipFile(wmr_lag_fmu).read("modelDescription.xml").decode()
    assert 'generationTool="PythonFMU' in text  # made by the other exporter, not by plant_fmu
    assert validate_fmu(str(wmr_lag_fmu)) == []


def _open(fmu: Path, instance: str, **parameters: float) -> FmuPlant:
    return FmuPlant(fmu, instance, WMR_IN, WMR_OUT, {"px0": 1.0, "py0": 2.0, "v0": 0.5, "phi0": 0.3, **parameters})


def _commands(t: float) -> tuple[float, ...]:
    return (0.5 + 0.5 * math.sin(3.0 * t), 0.4 * math.cos(2.0 * t), 0.05 * math.sin(5.0 * t), 0.0, 0.1, 0.0)


def test_short_lag_matches_the_builtin_wmr_within_the_lag_bound(wmr_lag_fmu: Path) -> None:
    """With a first-order lag ``a' = (u - a) / tau``, ``∫ (u - a) dt = tau (a(T) - a(0))``: the lagged robot's
    speed and heading trail the lag-free ones by exactly ``tau a(T)``, at most ``tau max|u|``, and its
    position by at most ``T tau (max|ua| + max|v| max|uw|)``. With tau = 1 ms and 10 RK4 sub-steps of 0.1
    ms (RK4 error ~1e-12) the built-in WMR FMU of eq. (29) must stay inside those bounds."""
    tau, h, n = 1e-3, 1e-3, 1000
    lag, ref = _open(wmr_lag_fmu, "lag", tau=tau), _open(resolve_fmu("builtin:wmr"), "wmr")
    assert lag.outputs() == ref.outputs() == (1.0, 2.0, 0.5, 0.3)
    worst = np.zeros(4)
    for k in range(n):
        u = _commands(k * h)
        x, y = lag.step(k * h, h, u), ref.step(k * h, h, u)
        worst = np.maximum(worst, np.abs(np.subtract(x, y)))
        v_max = max(abs(x[2]), abs(y[2]))
    lag.close()
    ref.close()
    ua_max, uw_max, T = 1.0, 0.4, n * h
    assert worst[2] <= tau * ua_max and worst[3] <= tau * uw_max
    assert max(worst[:2]) <= T * tau * (ua_max + v_max * uw_max)
    assert worst[2] > 0.1 * tau * 0.5  # and it does lag: the models are not the same


def test_long_lag_delays_the_response(wmr_lag_fmu: Path) -> None:
    """A step of ua = 1, uw = 0.5 from rest of the actuators with tau = 0.5 s: the delivered acceleration
    is 1 - exp(-t/tau), so ``v(T) = v0 + T - tau (1 - exp(-T/tau))`` (the built-in WMR: ``v0 + T``)."""
    tau, h, n = 0.5, 1e-3, 1000
    lag, ref = _open(wmr_lag_fmu, "slow", tau=tau), _open(resolve_fmu("builtin:wmr"), "fast")
    for k in range(n):
        x, y = lag.step(k * h, h, (1.0, 0.5, 0, 0, 0, 0)), ref.step(k * h, h, (1.0, 0.5, 0, 0, 0, 0))
    lag.close()
    ref.close()
    T = n * h
    lagged = T - tau * (1.0 - math.exp(-T / tau))
    assert x[2] == pytest.approx(0.5 + lagged, abs=1e-12) and x[3] == pytest.approx(0.3 + 0.5 * lagged, abs=1e-12)
    assert y[2] == pytest.approx(0.5 + T, abs=1e-12)
    assert y[2] - x[2] > 0.4  # tau (1 - e^-2) = 0.43 m/s behind


def _spec(tmp_path: Path, fmu: Path, **plant: Any) -> PlantSpec:
    table = _paper(0.01, plants={"lag": {**_plant(fmu), **plant}})
    table["followers"][0]["plant"] = "lag"
    return load(_write(tmp_path / "s.toml", table)).agents[1].plant


@pytest.mark.parametrize(
    ("change", "culprit"),
    [
        ({"control_inputs": ["ux", "uw"]}, "control_inputs: unknown input variable 'ux'"),
        (
            {"disturbance_inputs": ["d1", "d2", "d3", "px"]},
            "disturbance_inputs: variable 'px' has causality 'output', it cannot be used as input",
        ),
        ({"outputs": ["px", "py", "v", "heading"]}, "outputs: unknown output variable 'heading'"),
        ({"parameters": {"mass": 2.0}}, "parameters: unknown parameter variable 'mass'"),
    ],
)
def test_a_plant_declaration_that_does_not_fit_the_fmu_names_plant_file_and_variable(
    tmp_path: Path, wmr_lag_fmu: Path, change: dict[str, Any], culprit: str
) -> None:
    with pytest.raises(PlantError) as info:
        check_plant(_spec(tmp_path, wmr_lag_fmu, **change), "s.toml")
    assert str(info.value).startswith(f"s.toml: plants.lag (FMU {wmr_lag_fmu}): {culprit}")


def test_missing_fmu_and_one_fmpy_finds_invalid(tmp_path: Path) -> None:
    with pytest.raises(PlantError, match=r"plants.lag: FMU file not found: .*nowhere.fmu"):
        check_plant(_spec(tmp_path, tmp_path / "nowhere.fmu"))
    # the same class with pythonfmu's own model description, which lacks ModelStructure/InitialUnknowns
    script = tmp_path / "plain.py"
    script.write_text(
        "from pythonfmu import Fmi2Slave\nfrom wmr_lag import WmrLag\n\n\nclass Plain(WmrLag):\n"
        "    def to_xml(self, model_options=None):\n"
        "        return Fmi2Slave.to_xml(self, model_options or {})\n"
    )
    shutil.copy(REPO / "examples" / "plants" / "wmr_lag.py", tmp_path / "wmr_lag.py")
    plain = _pythonfmu_build(script, tmp_path / "out", tmp_path / "wmr_lag.py")
    with pytest.raises(PlantError, match="validate_fmu found 1 problem.*InitialUnknowns.*plants.lag.validate = false"):
        check_plant(_spec(tmp_path, plain))
    assert check_plant(_spec(tmp_path, plain, validate=False)) == plain.resolve()


def _swarm_equal_to_reference(scenario: Path, run: str, out: Path) -> Trajectory:
    """``up`` of ``scenario`` (real processes): it succeeds, leaves nothing behind and equals the reference."""
    res = up("--scenario", str(scenario), "--run", run, "--out", str(out), "--no-figures")
    assert res.returncode == 0, res.stdout + res.stderr
    no_orphans(run)
    swarm = Trajectory.from_csv(out / "trajectories.csv")
    assert_same(swarm, reference_of(out))
    return swarm


@pytest.mark.slow
def test_pythonfmu_plant_in_a_swarm_equals_reference_and_converges(tmp_path: Path, wmr_lag_fmu: Path) -> None:
    """Followers on the pythonfmu WMR with a 20 ms actuator lag, named by a path relative to the scenario."""
    shutil.copy(wmr_lag_fmu, tmp_path / "plants.fmu")
    table = _paper(2.0, plants={"wmr-lag": _plant("plants.fmu", tau=0.02)})
    for follower in table["followers"]:
        follower["plant"] = "wmr-lag"
    out = tmp_path / "out"
    swarm = _swarm_equal_to_reference(_write(tmp_path / "lag.toml", table), "t-pyfmu", out)
    for i in swarm.followers:
        e = np.hypot(*swarm.errors(i)[:, :2].T)  # distance to the leader's position (no formation offsets)
        assert e[0] > 1.7 and e[-200:].max() < 0.05, (i, e[0], e[-200:].max())
    assert load(out / "scenario.toml").agents[1].plant.fmu == str((tmp_path / "plants.fmu").resolve())
    # the lag is really there: the same swarm on the built-in WMR (no lag) moves otherwise
    for follower in table["followers"]:
        follower["plant"] = "wmr"
    builtin = reference.run(load(_write(tmp_path / "builtin.toml", table))).trajectory
    assert np.abs(builtin.x[1][:, 2] - swarm.x[1][:, 2]).max() > 0.01


# --- the user's controller ------------------------------------------------------------------------


@pytest.mark.slow
def test_controller_from_a_file_outside_the_package_runs_in_a_swarm(tmp_path: Path) -> None:
    (tmp_path / "laws").mkdir()
    shutil.copy(PD_FILE, tmp_path / "laws" / "pd.py")
    table = _paper(1.0)
    table["controller"] = {"kind": "laws/pd.py:PdConsensus", "kp": 4.0, "kd": 3.0}
    scenario, out = _write(tmp_path / "pd.toml", table), tmp_path / "out"
    swarm = _swarm_equal_to_reference(scenario, "t-userctl", out)
    assert json.loads((out / "metrics.json").read_text())["controller"] == f"{tmp_path / 'laws' / 'pd.py'}:PdConsensus"
    # it is really the user's law: the built-in SMC on the same scenario computes other inputs, and
    # the recorded u at step 0 is the PD law's (kp, kd) applied to the neighbourhood error
    table["controller"] = {"kind": "smc"}
    smc = reference.run(load(_write(tmp_path / "smc.toml", table))).trajectory
    assert not np.array_equal(swarm.u[1], smc.u[1])
    assert np.allclose(swarm.s[1][0], _pd_s0(load(scenario), 1), rtol=1e-12, atol=1e-12)


def _pd_s0(scenario: Any, i: int) -> np.ndarray:
    """S_i = kp e_pos + kd e_vel at step 0, with the neighbourhood error of eq. (9) computed here."""
    a, x = scenario.graph_at(0).adjacency, {agent.id: agent.initial for agent in scenario.agents}
    z = {j: np.array([p[0], p[1], p[2] * math.cos(p[3]), p[2] * math.sin(p[3])]) for j, p in x.items()}
    e = sum(a[i, j] * (z[i] - z[j]) for j in z if a[i, j] > 0)
    return 4.0 * e[:2] + 3.0 * e[2:]


def _kind_error(tmp_path: Path, kind: str, **params: Any) -> str:
    table = _paper(0.01)
    table["controller"] = {"kind": kind, **params}
    with pytest.raises(ScenarioError) as info:
        load(_write(tmp_path / "bad.toml", table))
    return str(info.value)


def test_bad_controller_kinds_name_file_field_and_problem(tmp_path: Path) -> None:
    laws = tmp_path / "laws.py"
    laws.write_text(
        "def gain():\n    return 1\n\n\nclass NoLaw:\n    pass\n\n\nclass TwoArgs:\n"
        "    validate = classmethod(lambda cls, params: None)\n\n"
        "    def __init__(self, params):\n        pass\n\n    def __call__(self, t, me, nbs):\n"
        "        pass\n\n\nclass Crashes(TwoArgs):\n    def __init__(self, params, plant_model):\n"
        "        pass\n\n    @classmethod\n    def validate(cls, params):\n"
        "        return params['needed']\n"
    )
    (tmp_path / "broken.py").write_text("1 / 0\n")
    prefix = "bad.toml: controller.kind: "
    assert _kind_error(tmp_path, "nowhere.py:Law").startswith(
        f"{prefix}{tmp_path / 'nowhere.py'}: cannot read the controller"
    )
    assert _kind_error(tmp_path, "laws.py:Law").startswith(
        f"{prefix}{laws} has no attribute 'Law' (classes defined there: Crashes, NoLaw, TwoArgs)"
    )
    assert _kind_error(tmp_path, "laws.py:gain").startswith(f"{prefix}gain is a function, not a class")
    assert _kind_error(tmp_path, "laws.py:NoLaw").startswith(
        f"{prefix}NoLaw is not a Controller: it lacks validate(params), a classmethod raising ValueError and "
        "__call__(self, t, me, neighbours) -> ControlOutput"
    )
    assert _kind_error(tmp_path, "laws.py:TwoArgs").startswith(
        f"{prefix}TwoArgs is not a Controller: it must be built as TwoArgs(params, plant_model)"
    )
    assert _kind_error(tmp_path, "broken.py:Law").startswith(
        f"{prefix}{tmp_path / 'broken.py'}: running the file failed: ZeroDivisionError"
    )
    assert _kind_error(tmp_path, "laws.py:Crashes") == (
        "bad.toml: controller: Crashes.validate(params) raised KeyError: 'needed'"
    )
    assert _kind_error(tmp_path, "no_such_pkg.laws:Law").startswith(f"{prefix}no module named 'no_such_pkg'")
    assert _kind_error(tmp_path, "json:loads").startswith(f"{prefix}loads is a function, not a class")
    assert _kind_error(tmp_path, "pid").startswith(f"{prefix}unknown controller; known: linear, pt30, smc, smc-sat")
    shutil.copy(PD_FILE, tmp_path / "pd.py")
    assert _kind_error(tmp_path, "pd.py:PdConsensus", kp=-1) == (
        "bad.toml: controller: controller.kp: must be a number > 0 (got -1)"
    )


def test_controller_path_is_relative_to_the_scenario_and_its_content_is_fingerprinted(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    for folder in ("a/laws", "b/laws"):
        (tmp_path / folder).mkdir(parents=True)
        shutil.copy(PD_FILE, tmp_path / folder / "pd.py")
    table = _paper(0.01)
    table["controller"] = {"kind": "laws/pd.py:PdConsensus"}
    monkeypatch.chdir(tmp_path)  # not the scenario's folder
    first, elsewhere = load(_write(tmp_path / "a" / "s.toml", table)), load(_write(tmp_path / "b" / "s.toml", table))
    assert first.controller.kind == f"{tmp_path / 'a' / 'laws' / 'pd.py'}:PdConsensus"
    assert first.fingerprint() == elsewhere.fingerprint()  # the same file content in another folder
    (tmp_path / "a" / "laws" / "pd.py").write_text(PD_FILE.read_text() + "# changed\n")
    assert load(tmp_path / "a" / "s.toml").fingerprint() != first.fingerprint()
    # an override on the command line is relative to the working directory
    assert first.with_overrides(controller="b/laws/pd.py:PdConsensus").controller.kind == (
        f"{tmp_path / 'b' / 'laws' / 'pd.py'}:PdConsensus"
    )


def test_an_installed_package_registers_a_kind_by_entry_point(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    site = tmp_path / "site"
    (site / "swarm_pd_plugin-0.1.dist-info").mkdir(parents=True)
    (site / "swarm_pd_plugin-0.1.dist-info" / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: swarm-pd-plugin\nVersion: 0.1\n"
    )
    (site / "swarm_pd_plugin-0.1.dist-info" / "entry_points.txt").write_text(
        "[swarm.controllers]\npd-consensus = swarm_pd_plugin:PdConsensus\n"
    )
    shutil.copy(PD_FILE, site / "swarm_pd_plugin.py")
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.delitem(sys.modules, "swarm_pd_plugin", raising=False)
    table = _paper(0.01)
    table["controller"] = {"kind": "pd-consensus"}
    scenario = load(_write(tmp_path / "s.toml", table))
    assert scenario.controller.kind == "pd-consensus" and scenario.controller.source_digest is not None
    assert "installed (swarm.controllers): pd-consensus" in _kind_error(tmp_path, "pd")
    monkeypatch.delitem(sys.modules, "swarm_pd_plugin", raising=False)


def test_up_refuses_a_plant_that_does_not_fit_before_launching(tmp_path: Path, wmr_lag_fmu: Path) -> None:
    table = _paper(0.5, plants={"lag": {**_plant(wmr_lag_fmu), "control_inputs": ["ua", "steer"]}})
    table["followers"][2]["plant"] = "lag"
    res = up(
        "--scenario", str(_write(tmp_path / "s.toml", table)), "--run", "t-badplant", "--out", str(tmp_path / "out")
    )
    assert res.returncode == 2, res.stdout + res.stderr
    assert res.stderr.strip() == (
        f"error: {tmp_path / 's.toml'}: plants.lag (FMU {wmr_lag_fmu}): control_inputs: "
        "unknown input variable 'steer' (variables: d1, d2, d3, d4, max_step, phi, phi0, px, "
        "px0, py, py0, tau, ua, uw, v, v0)"
    )
    assert not (tmp_path / "out" / "logs").exists()  # nothing was started


def test_a_user_controller_that_fails_or_returns_wrong_sizes_faults_naming_agent_and_controller(tmp_path: Path) -> None:
    from agents.robot import AgentFault

    (tmp_path / "bad_laws.py").write_text(
        "from swarm.control.base import ControlOutput\n\n\nclass Base:\n"
        "    validate = classmethod(lambda cls, params: None)\n\n"
        "    def __init__(self, params, plant_model):\n        pass\n\n\n"
        "class Wide(Base):\n    def __call__(self, t, me, nbs):\n"
        "        return ControlOutput(u=(0.0, 0.0, 0.0), s=(0.0, 0.0), v=(0.0, 0.0))\n\n\n"
        "class Fails(Base):\n    def __call__(self, t, me, nbs):\n        return 1 / 0\n"
    )
    for law, problem in (
        ("Wide", "controller Wide: u has 3 entries; the plant has 2 control inputs"),
        ("Fails", "controller Fails failed at step 0: ZeroDivisionError: division by zero"),
    ):
        table = _paper(0.01)
        table["controller"] = {"kind": f"bad_laws.py:{law}"}
        with pytest.raises(AgentFault, match=f"^agent 1 \\(follower\\): {problem}"):
            reference.run(load(_write(tmp_path / f"{law}.toml", table)))


@pytest.mark.slow
def test_a_recorded_run_is_viewable_after_its_controller_file_is_gone(tmp_path: Path) -> None:
    from orchestrator.view import view_data

    shutil.copy(PD_FILE, tmp_path / "pd.py")
    table = _paper(0.05)
    table["controller"] = {"kind": "pd.py:PdConsensus"}
    out = tmp_path / "out"
    res = up(
        "--scenario", str(_write(tmp_path / "s.toml", table)), "--run", "t-gone", "--out", str(out), "--no-figures"
    )
    assert res.returncode == 0, res.stdout + res.stderr
    no_orphans("t-gone")
    (tmp_path / "pd.py").unlink()
    scenario = view_data.scenario_from_recording(out / "run.mcap")
    assert scenario.controller.kind == f"{tmp_path / 'pd.py'}:PdConsensus"
    with pytest.raises(ScenarioError, match="controller.kind: .*pd.py: cannot read the controller module"):
        load(out / "scenario.toml")  # running it again needs the file
