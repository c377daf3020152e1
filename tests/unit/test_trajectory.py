"""Trajectory: allocation, derived pose/errors, and the exact CSV round trip."""

import json
import math

import numpy as np
import pytest

from swarm.analysis.trajectory import BASE_COLUMNS, Trajectory, TrajectoryError, meta_path_for, wrap_angle

PAPER_OFFSETS = {1: [3.0, 3.0, 0.0, 0.0], 2: [0.0, 4.24, 0.0, 0.0], 3: [-3.0, 3.0, 0.0, 0.0]}
HEADER = "k,t,agent,sigma,px,py,v,phi,ex,ey,ev,ephi,z1,z2,z3,z4,u1,u2,s1,s2,v1,v2,gain1,gain2"


def wmr_swarm(n_steps=501, h=1e-3, seed=0):
    """Leader on a circle; followers at their offsets plus decaying errors with a small sinusoid."""
    rng = np.random.default_rng(seed)
    tr = Trajectory.allocate(
        h, n_steps, range(4), dict.fromkeys(range(4), "wmr"), PAPER_OFFSETS, dict.fromkeys(range(4), 4), 4, 2
    )
    t = tr.t
    tr.x[0][:] = np.column_stack([6 + np.sin(t), 1 + t, np.ones_like(t), np.full_like(t, 0.5 * np.pi)])
    for i in tr.agents:
        if i:
            decay = np.exp(-5 * t)[:, None] * np.array([0.9, -1.5, 0.25, 0.3]) * i
            tr.x[i][:] = tr.x[0] + [*PAPER_OFFSETS[i][:2], 0, 0] + decay + 0.01 * np.sin(5 * t)[:, None]
            tr.s[i][:] = rng.normal(size=(n_steps, 2))
            tr.v[i][:] = rng.normal(size=(n_steps, 2))
            tr.gain[i][:] = [1 / 3, 2 / 3]
        px, py, v, phi = tr.x[i].T
        tr.z[i][:] = np.column_stack([px, py, v * np.cos(phi), v * np.sin(phi)])
        tr.u[i][:] = rng.normal(size=(n_steps, 2))
    tr.sigma[:] = (np.arange(n_steps) // 100) % 4 + 1
    return tr


def mixed_swarm(n_steps=50):
    """A WMR leader, one double-integrator and one single-integrator follower (nz = 4)."""
    rng = np.random.default_rng(1)
    models = {0: "wmr", 1: "integrator", 2: "integrator"}
    tr = Trajectory.allocate(0.01, n_steps, range(3), models, {1: [1.0, 2.0]}, {0: 4, 1: 4, 2: 2}, 4, 2)
    for i in tr.agents:
        tr.x[i][:] = rng.normal(size=tr.x[i].shape)
        tr.z[i][:] = rng.normal(size=(n_steps, 4)) if i != 1 else tr.x[1]
        tr.u[i][:] = rng.normal(size=(n_steps, 2))
    tr.x[1][5, 2] = np.inf
    tr.sigma[:] = 2
    return tr


# ---------------------------------------------------------------------- allocation


def test_allocate_shapes_and_fill():
    tr = Trajectory.allocate(0.5, 5, [0, 1], {0: "wmr", 1: "integrator"}, {1: [1.0, 2.0]}, {0: 4, 1: 2}, 4, 2)
    assert tr.agents == (0, 1) and tr.followers == (1,)
    np.testing.assert_array_equal(tr.t, [0.0, 0.5, 1.0, 1.5, 2.0])
    assert tr.sigma.dtype.kind == "i" and (tr.sigma == -1).all()
    assert tr.x[0].shape == (5, 4) and tr.x[1].shape == (5, 2) and tr.z[1].shape == (5, 4)
    assert all(np.isnan(getattr(tr, f)[i]).all() for f in ("x", "z", "u", "s", "v", "gain") for i in (0, 1))
    np.testing.assert_array_equal(tr.offsets[0], np.zeros(4))  # leader omitted: zeros
    np.testing.assert_array_equal(tr.offsets[1], [1.0, 2.0, 0.0, 0.0])  # padded with zeros
    assert (tr.nz, tr.m, tr.nx, tr.n_steps, tr.duration) == (4, 2, {0: 4, 1: 2}, 5, 2.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"agents": [1, 2]}, "agents must be 0, 1"),
        ({"plant_models": {0: "wmr", 1: "car"}}, "plant model"),
        ({"nx": {0: 3, 1: 4}}, "a WMR has 4 outputs"),
        ({"offsets": {1: [1, 2, 3, 4, 5]}}, "offset has 5 components"),
        ({"h": 0.0}, "positive finite"),
    ],
)
def test_allocate_rejects_bad_input(kwargs, match):
    args = {
        "h": 0.1,
        "n_steps": 3,
        "agents": [0, 1],
        "plant_models": {0: "wmr", 1: "wmr"},
        "offsets": {},
        "nx": {0: 4, 1: 4},
        "nz": 4,
        "m": 2,
    }
    with pytest.raises(TrajectoryError, match=match):
        Trajectory.allocate(**{**args, **kwargs})


def test_record_and_truncated():
    tr = Trajectory.allocate(0.1, 4, [0, 1], {0: "wmr", 1: "wmr"}, {}, {0: 4, 1: 4}, 4, 2)
    tr.record(2, 1, x=[1, 2, 3, 4], z=[1, 2, 0, 3], u=[5, 6], s=[0.1, 0.2], gain=0.7)
    np.testing.assert_array_equal(tr.gain[1][2], [0.7, 0.7])
    assert np.isnan(tr.v[1][2]).all()
    short = tr.truncated(3)
    assert short.n_steps == 3 and short.x[1][2, 3] == 4.0
    short.x[1][2, 3] = 0.0
    assert tr.x[1][2, 3] == 4.0  # a copy, not a view


# ---------------------------------------------------------------------- pose and errors


def test_wrap_angle_half_open_interval():
    got = wrap_angle(np.array([math.pi, -math.pi, 3 * math.pi, 0.25, -0.25 - 2 * math.pi, np.nan]))
    np.testing.assert_allclose(got[:5], [math.pi, math.pi, math.pi, 0.25, -0.25], atol=1e-15)
    assert np.isnan(got[5])


def test_errors_by_hand():
    tr = Trajectory.allocate(1.0, 2, [0, 1], {0: "wmr", 1: "wmr"}, {1: [3.0, -1.0]}, {0: 4, 1: 4}, 4, 2)
    tr.x[0][:] = [[1.0, 2.0, 1.0, -math.pi + 0.1], [0.0, 0.0, 2.0, 0.5]]
    tr.x[1][:] = [[4.5, 0.5, 1.25, math.pi - 0.1], [3.0, -1.0, 2.0, 0.5 + math.pi]]
    e = tr.errors(1)
    np.testing.assert_allclose(e[0], [0.5, -0.5, 0.25, -0.2], atol=1e-12)  # heading wraps across +-pi
    np.testing.assert_allclose(e[1], [0.0, 0.0, 0.0, math.pi], atol=1e-12)  # +pi stays +pi
    np.testing.assert_array_equal(tr.errors(0)[:, :3], np.zeros((2, 3)))


def test_pose_of_integrators():
    tr = mixed_swarm()
    p1, p2 = tr.pose(1), tr.pose(2)
    z1 = tr.z[1]
    np.testing.assert_array_equal(p1[:, :2], z1[:, :2])
    np.testing.assert_array_equal(p1[:, 2], np.hypot(z1[:, 2], z1[:, 3]))
    np.testing.assert_array_equal(p1[:, 3], np.arctan2(z1[:, 3], z1[:, 2]))
    np.testing.assert_array_equal(p2[:, :2], tr.z[2][:, :2])
    assert tr.pose(0).tolist() == tr.x[0].tolist()


def test_pose_single_integrator_has_no_speed_or_heading():
    tr = Trajectory.allocate(0.1, 3, [0, 1], dict.fromkeys((0, 1), "integrator"), {1: [1.0, 1.0]}, {0: 2, 1: 2}, 2, 2)
    tr.z[0][:] = [[0.0, 0.0]] * 3
    tr.z[1][:] = [[1.5, 0.5]] * 3
    assert np.isnan(tr.pose(1)[:, 2:]).all()
    np.testing.assert_allclose(tr.errors(1)[:, :2], [[0.5, -0.5]] * 3)
    np.testing.assert_allclose(tr.z_errors(1), [[0.5, -0.5]] * 3)


def test_z_errors_of_paper_formation():
    tr = wmr_swarm()
    for i in tr.followers:
        np.testing.assert_array_equal(tr.z_errors(i), tr.z[i] - tr.z[0] - np.array(PAPER_OFFSETS[i]))


# ---------------------------------------------------------------------- CSV


def test_csv_header_rows_and_empty_nan(tmp_path):
    tr = wmr_swarm(n_steps=3)
    path = tr.to_csv(tmp_path / "trajectories.csv")
    lines = path.read_text().splitlines()
    assert lines[0] == HEADER
    assert len(lines) == 1 + 3 * 4
    rows = [line.split(",") for line in lines[1:]]
    assert [(r[0], r[2]) for r in rows[:5]] == [("0", "0"), ("0", "1"), ("0", "2"), ("0", "3"), ("1", "0")]
    leader = dict(zip(lines[0].split(","), rows[0], strict=True))
    assert leader["s1"] == leader["v2"] == leader["gain1"] == ""  # NaN is an empty field
    assert float(rows[5][1]) == tr.t[1] and int(rows[5][3]) == tr.sigma[1]
    assert len(rows[0]) == len(BASE_COLUMNS) + 12
    assert json.loads(meta_path_for(path).read_text())["plant_models"] == dict.fromkeys("0123", "wmr")


@pytest.mark.slow  # 3.4 s: 40,000 rows written and read
def test_csv_round_trip_is_exact_at_1khz(tmp_path):
    tr = wmr_swarm(n_steps=10_001)
    path = tr.to_csv(tmp_path / "trajectories.csv")
    back = Trajectory.from_csv(path)
    assert back.equals(tr)
    assert back.sigma.dtype.kind == "i"
    np.testing.assert_array_equal(back.errors(2), tr.errors(2))


def test_csv_of_a_run_stopped_early_keeps_every_step_and_its_exact_values(tmp_path):
    """A faulted run's steps after its stop hold nothing but their keys: written as empty fields."""
    tr = wmr_swarm(n_steps=200)
    for i in tr.agents:
        for arr in (tr.x[i], tr.z[i], tr.u[i], tr.s[i], tr.v[i], tr.gain[i]):
            arr[120:] = np.nan
    tr.x[2][50:60] = np.nan  # one robot's gap mid-run: its other fields stay
    path = tr.to_csv(tmp_path / "trajectories.csv")
    lines = path.read_text().splitlines()
    assert len(lines) == 1 + 200 * 4
    assert lines[1 + 150 * 4 + 3] == f"150,{tr.t[150]:.17g},3,{tr.sigma[150]}" + "," * (len(HEADER.split(",")) - 4)
    assert Trajectory.from_csv(path).equals(tr)


def test_csv_round_trip_mixed_plants_with_raw_outputs(tmp_path):
    tr = mixed_swarm()
    path = tr.to_csv(tmp_path / "run.csv")
    header = path.read_text().splitlines()[0]
    assert header == HEADER + ",x1,x2,x3,x4"
    back = Trajectory.from_csv(path)
    assert back.equals(tr) and back.plant_models == tr.plant_models
    assert back.x[1][5, 2] == np.inf


def test_from_csv_reads_meta_from_metrics_json(tmp_path):
    tr = wmr_swarm(n_steps=20)
    path = tr.to_csv(tmp_path / "trajectories.csv", write_meta=False)
    with pytest.raises(TrajectoryError, match="no metadata"):
        Trajectory.from_csv(path)
    metrics = tmp_path / "metrics.json"
    metrics.write_text(json.dumps({"swarm": {}, "trajectory": tr.meta()}))
    assert Trajectory.from_csv(path, meta=metrics).equals(tr)
    assert Trajectory.from_csv(path, meta=tr.meta()).equals(tr)


def test_from_csv_rejects_bad_files(tmp_path):
    tr = wmr_swarm(n_steps=4)
    path = tr.to_csv(tmp_path / "t.csv")
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines[:-1]) + "\n")  # a row missing
    with pytest.raises(TrajectoryError, match="not a multiple"):
        Trajectory.from_csv(path)
    path.write_text("\n".join([lines[0], lines[2], lines[1], *lines[3:]]) + "\n")  # agents swapped
    with pytest.raises(TrajectoryError, match="step-major"):
        Trajectory.from_csv(path)
    path.write_text(lines[0] + "\n" + lines[1].replace(",", ",x", 1) + "\n")
    with pytest.raises(TrajectoryError, match="malformed"):
        Trajectory.from_csv(path)


def test_equals_detects_a_single_bit():
    a, b = wmr_swarm(n_steps=10), wmr_swarm(n_steps=10)
    assert a.equals(b)
    b.u[2][7, 1] = np.nextafter(b.u[2][7, 1], np.inf)
    assert not a.equals(b)
