"""The plant FMUs stepped for real: eq. (29) and the integrator chain against independent integrations,
fmpy against a second FMI importer (libcosim), and the FmuPlant error contract."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy.fmi2 import FMU2Slave
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from plant_fmu import FmuPlant, PlantError, resolve_fmu
from plant_fmu.unpack import unpack
from tests.support import rk4

WMR_IN = ["ua", "uw", "d1", "d2", "d3", "d4"]
WMR_OUT = ["px", "py", "v", "phi"]
WMR_X0 = {"px0": 0.5, "py0": -1.0, "v0": 0.8, "phi0": 0.3}


def wmr_inputs(t: float) -> list[float]:
    """Non-trivial controls and sinusoidal disturbances, sampled at the start of each step (ZOH)."""
    return [
        0.2 + 0.5 * math.sin(0.7 * t),
        0.3 * math.cos(0.5 * t),
        0.05 * math.sin(2.0 * t),
        0.04 * math.cos(1.5 * t),
        0.1 * math.sin(t),
        0.02 * math.sin(3.0 * t),
    ]


def wmr_rhs(_t: float, x: np.ndarray, w: list[float]) -> list[float]:
    """Eq. (29) with additive disturbances: px'=v cos(phi)+d1, py'=v sin(phi)+d2, v'=ua+d3, phi'=uw+d4."""
    ua, uw, d1, d2, d3, d4 = w
    return [x[2] * math.cos(x[3]) + d1, x[2] * math.sin(x[3]) + d2, ua + d3, uw + d4]


def run_plant(plant: FmuPlant, h: float, steps: int, inputs, t0: float = 0.0) -> np.ndarray:
    out = [plant.outputs()]
    for k in range(steps):
        t = t0 + k * h
        out.append(plant.step(t, h, inputs(t)))
    return np.array(out)


@pytest.fixture(scope="module")
def wmr_fmu():
    return resolve_fmu("builtin:wmr")


def wmr_plant(fmu, name: str = "wmr", max_step: float = 1e-3, **x0: float) -> FmuPlant:
    return FmuPlant(fmu, name, WMR_IN, WMR_OUT, {**WMR_X0, **x0, "max_step": max_step})


def test_wmr_matches_a_tight_scipy_integration_of_eq_29(wmr_fmu):
    h, steps = 0.01, 400
    with wmr_plant(wmr_fmu) as plant:
        fmu_traj = run_plant(plant, h, steps, wmr_inputs)
    x = np.array([WMR_X0[k] for k in ("px0", "py0", "v0", "phi0")])
    ref = [x]
    for k in range(steps):
        w = wmr_inputs(k * h)
        sol = solve_ivp(wmr_rhs, (k * h, (k + 1) * h), x, args=(w,), method="DOP853", rtol=1e-12, atol=1e-13)
        x = sol.y[:, -1]
        ref.append(x)
    err = np.max(np.abs(fmu_traj - np.array(ref)))
    assert err < 1e-9, err
    assert np.ptp(fmu_traj[:, 0]) > 1.0 and np.ptp(fmu_traj[:, 3]) > 0.5  # the robot really moved and turned


def rk4_python(x: list[float], w: list[float], h: float, max_step: float) -> list[float]:
    """The documented scheme written independently: n = ceil(h/max_step - 1e-9) classical RK4 steps."""
    n = max(1, math.ceil(h / max_step - 1e-9))
    dt = h / n
    for _ in range(n):
        x = list(rk4(lambda y, _t: wmr_rhs(0, y, w), x, 0.0, dt))
    return x


@pytest.mark.parametrize("max_step", [1e-3, 0.01 / 3, 0.0034, 0.02])
def test_wmr_uses_the_documented_rk4_sub_steps(wmr_fmu, max_step):
    h = 0.01
    with wmr_plant(wmr_fmu, max_step=max_step) as plant:
        x = list(plant.outputs())
        for k in range(50):
            w = wmr_inputs(k * h)
            x = rk4_python(x, w, h, max_step)
            assert np.max(np.abs(np.array(plant.step(k * h, h, w)) - x)) < 1e-13


def test_rk4_error_is_fourth_order_in_max_step(wmr_fmu):
    h, steps = 0.2, 20
    errors = []
    for max_step in (0.2, 0.1):
        with wmr_plant(wmr_fmu, max_step=max_step) as plant:
            coarse = run_plant(plant, h, steps, wmr_inputs)
        with wmr_plant(wmr_fmu, max_step=1e-4) as plant:
            fine = run_plant(plant, h, steps, wmr_inputs)
        errors.append(np.max(np.abs(coarse - fine)))
    assert 10.0 < errors[0] / errors[1] < 24.0, errors


def chain_matrices(order: int, dim: int) -> tuple[np.ndarray, np.ndarray]:
    """x' = A x + B w with w = [u, d]: block_b' = block_{b+1} + d_b, block_R' = u + d_R."""
    nx = order * dim
    a = np.zeros((nx, nx))
    a[: nx - dim, dim:] = np.eye(nx - dim)
    b = np.zeros((nx, dim + nx))
    b[nx - dim :, :dim] = np.eye(dim)
    b[:, dim:] = np.eye(nx)
    return a, b


@pytest.mark.parametrize(("order", "dim"), [(1, 1), (1, 2), (2, 2), (3, 1)])
def test_integrator_chain_matches_the_exact_zoh_discretisation(order, dim):
    nx, h, steps = order * dim, 0.01, 300
    fmu = resolve_fmu(f"builtin:integrator_o{order}_n{dim}")
    names_x = [f"x{i + 1}" for i in range(nx)]
    names_w = [f"u{j + 1}" for j in range(dim)] + [f"d{i + 1}" for i in range(nx)]
    x0 = np.linspace(-1.0, 2.0, nx)

    def inputs(t: float) -> list[float]:
        return [math.sin(0.9 * t + j) for j in range(dim)] + [0.1 * math.cos(2 * t + i) for i in range(nx)]

    params = {f"x{i + 1}_0": float(x0[i]) for i in range(nx)} | {"max_step": 1e-3}
    with FmuPlant(fmu, "chain", names_w, names_x, params) as plant:
        fmu_traj = run_plant(plant, h, steps, inputs)
    a, b = chain_matrices(order, dim)
    m = np.zeros((nx + b.shape[1], nx + b.shape[1]))
    m[:nx, :nx], m[:nx, nx:] = a, b
    phi = expm(m * h)
    ad, bd = phi[:nx, :nx], phi[:nx, nx:]
    x, ref = x0, [x0]
    for k in range(steps):
        x = ad @ x + bd @ np.array(inputs(k * h))
        ref.append(x)
    err = np.max(np.abs(fmu_traj - np.array(ref)))
    assert err < 1e-11, err


def test_fmu_plant_is_bit_identical_to_fmpys_own_wrapper(wmr_fmu):
    h, steps = 1e-3, 300
    with wmr_plant(wmr_fmu, max_step=1e-4) as plant:
        fast = run_plant(plant, h, steps, wmr_inputs)
    unzipdir, md = unpack(wmr_fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(guid=md.guid, unzipDirectory=str(unzipdir), modelIdentifier="wmr", instanceName="ref")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.setReal([vr[k] for k in WMR_X0] + [vr["max_step"]], [*WMR_X0.values(), 1e-4])
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    out_vr = [vr[n] for n in WMR_OUT]
    ref = [slave.getReal(out_vr)]
    for k in range(steps):
        slave.setReal([vr[n] for n in WMR_IN], wmr_inputs(k * h))
        slave.doStep(k * h, h)
        ref.append(slave.getReal(out_vr))
    slave.terminate()
    slave.freeInstance()
    assert np.array_equal(fast, np.array(ref))


def cosim_trajectory(fmu, in_names, out_names, params, h: float, steps: int, inputs) -> np.ndarray:
    """The same experiment run by libcosim (Open Simulation Platform), an independent FMI importer."""
    cosim_exec = pytest.importorskip("libcosimpy.CosimExecution", reason="libcosimpy has no wheel here")
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    execution = cosim_exec.CosimExecution.from_step_size(step_size=round(h * 1e9))  # nanoseconds
    slave = execution.add_local_slave(CosimLocalSlave(fmu_path=str(fmu), instance_name="cross"))
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(slave)}
    manipulator = CosimManipulator.create_override()
    observer = CosimObserver.create_last_value()
    execution.add_manipulator(manipulator)
    execution.add_observer(observer)
    for name, value in params.items():
        assert execution.real_initial_value(slave, refs[name], value)
    in_refs, out_refs = [refs[n] for n in in_names], [refs[n] for n in out_names]
    traj = []
    for k in range(steps):
        manipulator.slave_real_values(slave, in_refs, inputs(k * h))
        assert execution.step(1)
        traj.append(observer.last_real_values(slave, out_refs))
    return np.array(traj)


def test_wmr_runs_identically_in_libcosim(wmr_fmu):
    h, steps = 1e-3, 2000
    params = {**WMR_X0, "max_step": 1e-4}
    theirs = cosim_trajectory(wmr_fmu, WMR_IN, WMR_OUT, params, h, steps, wmr_inputs)
    with wmr_plant(wmr_fmu, max_step=1e-4) as plant:
        ours = run_plant(plant, h, steps, wmr_inputs)[1:]
    assert np.max(np.abs(ours - theirs)) <= 1e-12
    assert np.max(np.abs(ours[-1] - ours[0])) > 0.1


def test_double_integrator_runs_identically_in_libcosim():
    fmu = resolve_fmu("builtin:integrator_o2_n2")
    ins, outs = ["u1", "u2", "d1", "d2", "d3", "d4"], ["x1", "x2", "x3", "x4"]
    params = {"x1_0": 1.0, "x2_0": -2.0, "x3_0": 0.5, "x4_0": 0.0, "max_step": 1e-4}

    def inputs(t: float) -> list[float]:
        return [math.cos(t), math.sin(2 * t), 0.01, -0.02, 0.1 * math.sin(t), 0.0]

    theirs = cosim_trajectory(fmu, ins, outs, params, 1e-3, 1000, inputs)
    with FmuPlant(fmu, "di", ins, outs, params) as plant:
        ours = run_plant(plant, 1e-3, 1000, inputs)[1:]
    assert np.max(np.abs(ours - theirs)) <= 1e-12


def test_two_instances_in_one_process_do_not_interfere(wmr_fmu):
    h, steps = 1e-3, 200

    def other_inputs(t: float) -> list[float]:
        return [-0.4, 0.8 * math.sin(t), 0.0, 0.01, 0.0, 0.0]

    with wmr_plant(wmr_fmu, "alone1") as p:
        alone1 = run_plant(p, h, steps, wmr_inputs)
    with wmr_plant(wmr_fmu, "alone2", px0=-3.0, phi0=2.0) as p:
        alone2 = run_plant(p, h, steps, other_inputs)
    with wmr_plant(wmr_fmu, "r1") as p1, wmr_plant(wmr_fmu, "r2", px0=-3.0, phi0=2.0) as p2:
        both1, both2 = [p1.outputs()], [p2.outputs()]
        for k in range(steps):
            t = k * h
            both2.append(p2.step(t, h, other_inputs(t)))
            both1.append(p1.step(t, h, wmr_inputs(t)))
    assert np.array_equal(alone1, np.array(both1))
    assert np.array_equal(alone2, np.array(both2))
    assert not np.array_equal(alone1, alone2)


def test_initial_outputs_are_the_initial_state_as_python_floats(wmr_fmu):
    with wmr_plant(wmr_fmu) as plant:
        out = plant.outputs()
        assert out == (0.5, -1.0, 0.8, 0.3)
        assert all(type(v) is float for v in out)
        stepped = plant.step(0.0, 1e-3, np.zeros(6))
        assert all(type(v) is float for v in stepped)


def test_start_time_is_honoured(wmr_fmu):
    plant = FmuPlant(wmr_fmu, "late", WMR_IN, WMR_OUT, WMR_X0, start_time=5.0)
    try:
        plant.step(5.0, 0.01, [0.0] * 6)
        with pytest.raises(PlantError, match=r"fmi2DoStep\(t=0.0.*does not match the FMU's time 5.01"):
            plant.step(0.0, 0.01, [0.0] * 6)
    finally:
        plant.close()


@pytest.mark.parametrize(
    ("inputs", "outputs", "params", "culprit"),
    [
        (["ua", "steer"], WMR_OUT, {}, "unknown input variable 'steer'"),
        (WMR_IN, ["px", "theta"], {}, "unknown output variable 'theta'"),
        (WMR_IN, WMR_OUT, {"mass": 1.0}, "unknown parameter variable 'mass'"),
        (["px"], WMR_OUT, {}, "variable 'px' has causality 'output', it cannot be used as input"),
    ],
)
def test_bad_variable_names_raise_plant_error_naming_variable_and_fmu(wmr_fmu, inputs, outputs, params, culprit):
    with pytest.raises(PlantError, match=culprit) as info:
        FmuPlant(wmr_fmu, "bad", inputs, outputs, params)
    assert str(wmr_fmu) in str(info.value) and "'bad'" in str(info.value)


def test_non_finite_input_is_rejected_by_the_fmu_with_its_log_message(wmr_fmu):
    with wmr_plant(wmr_fmu, "nan") as plant:
        with pytest.raises(PlantError, match=r"wmr.fmu instance 'nan'.*fmi2SetReal.*ua=nan.*is not finite"):
            plant.step(0.0, 1e-3, [math.nan, 0, 0, 0, 0, 0])
        with pytest.raises(PlantError, match="uw=inf"):
            plant.step(0.0, 1e-3, [0, math.inf, 0, 0, 0, 0])
        assert plant.step(0.0, 1e-3, [0.0] * 6)  # the instance is still usable


def test_diverging_state_raises_plant_error(wmr_fmu):
    with wmr_plant(wmr_fmu, "boom") as plant, pytest.raises(PlantError, match="fmi2DoStep.*non-finite"):
        plant.step(0.0, 1.0, [1e308, 0, 0, 0, 0, 0])


def test_wrong_number_of_inputs_and_closed_plant(wmr_fmu):
    plant = wmr_plant(wmr_fmu, "misc")
    with pytest.raises(PlantError, match="expected 6 numeric inputs"):
        plant.step(0.0, 1e-3, [0.0, 0.0])
    with pytest.raises(PlantError, match="expected 6 numeric inputs"):
        plant.step(0.0, 1e-3, ["fast"] * 6)
    plant.close()
    plant.close()
    with pytest.raises(PlantError, match="closed"):
        plant.step(0.0, 1e-3, [0.0] * 6)
    with pytest.raises(PlantError, match="closed"):
        plant.outputs()


def test_invalid_parameter_is_rejected(wmr_fmu):
    with pytest.raises(PlantError, match="initialisation failed.*max_step must be > 0"):
        FmuPlant(wmr_fmu, "p", WMR_IN, WMR_OUT, {"max_step": -1.0})
    with pytest.raises(PlantError, match="parameter 'v0' = nan is not finite"):
        FmuPlant(wmr_fmu, "p", WMR_IN, WMR_OUT, {"v0": math.nan})
