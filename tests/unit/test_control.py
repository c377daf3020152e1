"""The controllers and the WMR transforms: hand-checked pieces and a closed-loop check of section 6.

The closed-loop check is our own small simulation (RK4 of eq. 29 with the control held over each
step h = 1 ms, as the FMU does), independent of the runner and the FMUs, to show that the maths and
the default gains reproduce the paper's Figure 3.
"""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from swarm import wmr
from swarm.control import CONTROLLERS, ControlOutput, Neighbour, SelfState
from swarm.control.prescribed_time import PT30_DEFAULTS, PrescribedTimeController, mu, mu_rate
from swarm.control.smc import DEFAULT_K, SlidingModeController
from swarm.network.graphs import from_laplacian_blocks
from tests.support import rk4

PI = math.pi
PAPER_C = [[10.0, 0.0, 1.0, 0.0], [0.0, 8.0, 0.0, 1.0]]

# --- section 6 data ---------------------------------------------------------------------------

LAPLACIANS = [
    ([[3, -1, -1], [-1, 2, -1], [-1, -1, 2]], [-1, 0, 0]),
    ([[2, -1, 0], [-1, 2, -1], [0, -1, 2]], [-1, 0, -1]),
    ([[1, 0, 0], [0, 1, -1], [0, -1, 2]], [-1, 0, -1]),
    ([[2, -1, 0], [-1, 2, -1], [0, -1, 1]], [-1, 0, 0]),
]
GRAPHS = [from_laplacian_blocks(f"G{k + 1}", np.array(l1), np.array(l2)) for k, (l1, l2) in enumerate(LAPLACIANS)]
X0 = [(6.0, 1.0, 1.0, 0.5 * PI), (5.1, 2.5, 1.25, 0.5 * PI), (5.0, 2.5, 0.85, 0.15 * PI), (4.9, 2.5, 1.15, 0.3 * PI)]
DIST = {  # (amplitude, omega) per component, section 6
    1: ((0.2, 5.0), (0.2, 5.0), (0.6, 1.0), (0.8, 5.0)),
    2: ((0.18, 5.0), (0.18, 5.0), (0.5, 2.0), (0.7, 6.0)),
    3: ((0.22, 5.0), (0.22, 5.0), (0.7, 1.5), (0.9, 4.0)),
}
D_BOUND = [0.0] + [math.sqrt(sum(a * a for a, _ in DIST[i])) for i in (1, 2, 3)]
FORMATION = [(0.0,) * 4, (3.0, 3.0, 0.0, 0.0), (0.0, 4.24, 0.0, 0.0), (-3.0, 3.0, 0.0, 0.0)]
H = 1e-3
PERIOD_STEPS = 800  # 0.8 s switching, G1, G2, G3, G4 in turn


def disturbance(i: int, t: float) -> tuple[float, ...]:
    if i == 0:
        return (0.0, 0.0, 0.0, 0.0)
    return tuple(a * math.sin(w * t) for a, w in DIST[i])


def simulate(
    kind: str, params: dict, follower_plant: str = "wmr", duration: float = 10.0, offsets=None, leader_inputs=(0.0, 0.0)
):
    """Section 6: a WMR leader (inputs uF_d, omega_d) and 3 followers; returns t and e_i = z_i - z_0 - p_i."""
    offsets = offsets or [(0.0,) * 4] * 4
    model = "wmr" if follower_plant == "wmr" else "integrator"
    ctrls = {i: CONTROLLERS[kind](params, model) for i in (1, 2, 3)}
    # follower states: WMR x, or the double integrator's z (the same initial z, eq. 31)
    xs = [X0[0]] + [X0[i] if follower_plant == "wmr" else wmr.z_from_x(X0[i]) for i in (1, 2, 3)]
    n_steps = int(round(duration / H))
    ts = np.empty(n_steps)
    errs = np.empty((n_steps, 3, 4))
    outs: list[list[ControlOutput]] = []
    for k in range(n_steps):
        t = k * H
        graph = GRAPHS[(k // PERIOD_STEPS) % 4]
        zs = [wmr.z_from_x(xs[0])] + [wmr.z_from_x(x) if follower_plant == "wmr" else x for x in xs[1:]]
        us = [leader_inputs]
        step_out = []
        for i in (1, 2, 3):
            nbs = [Neighbour(j, w, zs[j], offsets[j], D_BOUND[j], j == 0) for j, w in graph.neighbours(i)]
            out = ctrls[i](t, SelfState(i, xs[i], zs[i], offsets[i], D_BOUND[i]), nbs)
            us.append(out.u)
            step_out.append(out)
        outs.append(step_out)
        ts[k] = t
        errs[k] = [[zs[i][c] - zs[0][c] - offsets[i][c] for c in range(4)] for i in (1, 2, 3)]
        for i in range(4):
            u = us[i]
            if i == 0 or follower_plant == "wmr":

                def f(x, tt, u=u, i=i):
                    return wmr.derivative(x, u, disturbance(i, tt))  # eq. (29)
            else:

                def f(x, tt, u=u, i=i):
                    d = disturbance(i, tt)
                    return (x[2] + d[0], x[3] + d[1], u[0] + d[2], u[1] + d[3])  # p' = v + d, v' = u + d

            xs[i] = rk4(f, xs[i], t, H)
    return ts, errs, outs


def position_error(ts, errs):
    return np.abs(errs[:, :, :2]).max(axis=(1, 2))


# --- eq. (29)-(33): the transforms ------------------------------------------------------------


def test_z_and_x_invert_each_other():
    rng = random.Random(1)
    for _ in range(200):
        x = (rng.uniform(-10, 10), rng.uniform(-10, 10), rng.uniform(0.01, 3), rng.uniform(-PI + 1e-6, PI))
        back = wmr.x_from_z(wmr.z_from_x(x))
        assert back == pytest.approx(x, abs=1e-12)
        z = (rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-2, 2), rng.uniform(-2, 2))
        assert wmr.z_from_x(wmr.x_from_z(z)) == pytest.approx(z, abs=1e-12)


def test_x_from_z_hint_chooses_the_branch():
    x = (1.0, 2.0, -0.8, 7.0)  # reversing, heading unwrapped beyond 2 pi
    z = wmr.z_from_x(x)
    assert wmr.x_from_z(z, phi_hint=7.1) == pytest.approx(x, abs=1e-12)
    fwd = wmr.x_from_z(z)
    assert fwd[2] == pytest.approx(0.8) and wmr.z_from_x(fwd) == pytest.approx(z, abs=1e-12)
    assert wmr.x_from_z((1.0, 2.0, 0.0, 0.0), phi_hint=0.3) == (1.0, 2.0, 0.0, 0.3)


def test_eq30_gives_the_commanded_z_acceleration():
    """d/dt of (z3, z4) along eq. (29) with u = eq. (30)(v) equals v (central differences)."""
    rng = random.Random(2)
    eps = 1e-6
    for _ in range(100):
        x = (rng.uniform(-5, 5), rng.uniform(-5, 5), rng.choice([-1, 1]) * rng.uniform(0.1, 3), rng.uniform(-PI, PI))
        v = (rng.uniform(-20, 20), rng.uniform(-20, 20))
        u = wmr.u_from_v(x, v)
        xdot = wmr.derivative(x, u)
        zp = wmr.z_from_x([a + eps * b for a, b in zip(x, xdot, strict=True)])
        zm = wmr.z_from_x([a - eps * b for a, b in zip(x, xdot, strict=True)])
        zdot = [(a - b) / (2 * eps) for a, b in zip(zp, zm, strict=True)]
        z = wmr.z_from_x(x)
        assert zdot == pytest.approx([z[2], z[3], v[0], v[1]], rel=1e-6, abs=1e-6)  # eq. (32), d = 0


def test_zero_speed_guard():
    assert wmr.effective_speed(0.0, 0.05) == 0.05  # sign(0) = +1
    assert wmr.effective_speed(0.01, 0.05) == 0.05
    assert wmr.effective_speed(-0.01, 0.05) == -0.05
    assert wmr.effective_speed(-2.0, 0.05) == -2.0
    ua, uw = wmr.u_from_v((0, 0, 0.0, 0.0), (0.0, 1.0), v_min=0.05)
    assert (ua, uw) == pytest.approx((0.0, 20.0))
    assert all(math.isfinite(c) for c in wmr.u_from_v((0, 0, -0.0, 1.0), (3.0, -4.0)))


def test_leader_v0_is_the_z_acceleration_of_the_leader():
    x0, uf, om = (6.0, 1.0, 1.3, 0.7), 0.4, -0.25
    eps = 1e-6
    xdot = wmr.derivative(x0, (uf, om))
    zp = wmr.z_from_x([a + eps * b for a, b in zip(x0, xdot, strict=True)])
    zm = wmr.z_from_x([a - eps * b for a, b in zip(x0, xdot, strict=True)])
    assert [(zp[c] - zm[c]) / (2 * eps) for c in (2, 3)] == pytest.approx(wmr.leader_v0(x0, uf, om), rel=1e-7)


# --- the SMCP pieces ----------------------------------------------------------------------------


def _example():
    """Follower 1 with the leader (a_10 = 1) and follower 2 (a_12 = 2), formation offsets."""
    me = SelfState(1, x=(1.0, 2.0, 0.5, 0.0), z=(1.0, 2.0, 0.5, 0.0), offset=(0.5, -1.0, 0.0, 0.0), d_bound=0.3)
    leader = Neighbour(0, 1.0, (0.0, 1.0, 1.0, 0.0), (0.0, 0.0, 0.0, 0.0), 0.0, True)
    other = Neighbour(2, 2.0, (2.0, 4.0, 0.2, 0.1), (1.0, 1.0, 0.0, 0.0), 0.5, False)
    return me, [leader, other]


def test_sliding_variable_by_hand():
    me, nbs = _example()
    ctrl = SlidingModeController({}, "integrator")
    # q_i = z_i - p_i = (0.5, 3, 0.5, 0); q_0 = (0, 1, 1, 0); q_2 = (1, 3, 0.2, 0.1)
    # sum_j a_ij (q_i - q_j) = 1*(0.5, 2, -0.5, 0) + 2*(-0.5, 0, 0.3, -0.1) = (-0.5, 2, 0.1, -0.2)
    # S = C @ that = (10*-0.5 + 0.1, 8*2 - 0.2) = (-4.9, 15.8)
    assert ctrl.sliding_variable(me, nbs) == pytest.approx((-4.9, 15.8))
    out = ctrl(0.0, me, nbs)
    k = DEFAULT_K
    assert out.s == pytest.approx((-4.9, 15.8))
    assert out.gain == (k, k)
    assert out.v == pytest.approx((-2 * 8 * -4.9 + 0.5 * k, -2 * 8 * 15.8 - 0.5 * k))  # eq. (17)
    assert out.u == out.v  # integrator plant: u = v


def test_wmr_output_applies_eq30():
    me, nbs = _example()
    ctrl = CONTROLLERS["smc"]({"v_min": 0.1}, "wmr")
    out = ctrl(0.0, me, nbs)
    assert out.u == pytest.approx(wmr.u_from_v(me.x, out.v, 0.1))


def test_sgn_versus_sat():
    smc = CONTROLLERS["smc"]({}, "integrator")
    sat = CONTROLLERS["smc-sat"]({"phi": 0.1}, "integrator")
    assert smc.switching((0.3, -0.02, 0.0)) == (1.0, -1.0, 0.0)
    assert sat.switching((0.3, -0.02, 0.0)) == pytest.approx((1.0, -0.2, 0.0))
    me, nbs = _example()
    big = smc(0.0, me, nbs), sat(0.0, me, nbs)  # |S| >> phi: the two agree
    assert big[0].v == pytest.approx(big[1].v)
    # on the surface neighbourhood they differ: a follower that sits at its leader's offset
    near = SelfState(1, (0.0, 1.0, 1.0, 0.0), (0.001, 1.0, 1.0, 0.0), (0.0,) * 4)
    lead = [Neighbour(0, 1.0, (0.0, 1.0, 1.0, 0.0), (0.0,) * 4, 0.0, True)]
    s1 = smc(0.0, near, lead)
    s2 = sat(0.0, near, lead)
    assert s1.s == pytest.approx((0.01, 0.0))
    assert s1.v[0] == pytest.approx(-16 * 0.01 - 0.5 * DEFAULT_K)
    assert s2.v[0] == pytest.approx(-16 * 0.01 - 0.5 * DEFAULT_K * 0.1)


def test_online_gain_by_hand():
    me, nbs = _example()
    params = {"gain": {"mode": "online", "mu0": 0.7, "lambda0_bar": 0.5, "lambda0": 0.2, "lipschitz": 2.0}}
    ctrl = CONTROLLERS["smc"](params, "wmr")
    mu_i = 1.0 * (0.5 * math.sqrt(0 + 1 + 1 + 0) + 0.2)  # leader is a neighbour, a_10 = 1
    l_ii = 3.0
    mu_p = l_ii * 0.3 + 2.0 * 0.5  # |l_11| d1 + |l_12| d2
    mu_bar = 2.0 * (l_ii * math.sqrt(1 + 4 + 0.25) + 2.0 * math.sqrt(4 + 16 + 0.04 + 0.01))
    c_norm = float(np.linalg.norm(np.array(PAPER_C), 2))
    k = 0.7 + (mu_i + mu_p + mu_bar) * c_norm  # eq. (20)
    assert ctrl.gain_terms(me, nbs) == pytest.approx((mu_i, mu_p, mu_bar))
    out = ctrl(0.0, me, nbs)
    assert out.gain == pytest.approx((k, k))
    s = ctrl.sliding_variable(me, nbs)
    assert out.v == pytest.approx([-2 * 8 * s[r] - 0.5 * k * math.copysign(1, s[r]) for r in range(2)])
    # no leader link: mu_i = 0; single integrator (n = m): mu_bar_i = 0
    single = CONTROLLERS["smc"]({"C": [[1.0, 0.0], [0.0, 1.0]], "gain": {"mode": "online"}}, "integrator")
    me2 = SelfState(1, (1.0, 1.0), (1.0, 1.0), (0.0, 0.0), 0.4)
    assert single.gain_terms(me2, [Neighbour(2, 1.5, (0.0, 0.0), (0.0, 0.0), 0.1)]) == pytest.approx(
        (0.0, 1.5 * 0.4 + 1.5 * 0.1, 0.0)
    )


def test_general_eta_matrix():
    me, nbs = _example()
    ctrl = CONTROLLERS["smc"]({"eta": [[2.0, 1.0], [0.0, 3.0]], "gain": {"k": 1.0}}, "integrator")
    s = ctrl.sliding_variable(me, nbs)
    out = ctrl(0.0, me, nbs)
    assert s[0] < 0 < s[1]
    assert out.v == pytest.approx((-2 * (2 * s[0] + s[1]) + 0.5, -2 * 3 * s[1] - 0.5))


def test_controllers_are_deterministic_and_return_plain_floats():
    me, nbs = _example()
    for kind, model in (
        ("smc", "wmr"),
        ("smc-sat", "wmr"),
        ("pt30", "wmr"),
        ("pt30", "integrator"),
        ("linear", "integrator"),
    ):
        ctrl = CONTROLLERS[kind]({}, model)
        a, b = ctrl(0.3, me, nbs), ctrl(0.3, me, nbs)
        assert a == b
        for vec in (a.u, a.s, a.v, a.gain):
            assert isinstance(vec, tuple) and all(type(c) is float for c in vec)
        # telemetry has one column per control input (s, v, gain) or no gain at all
        assert len(a.s) == len(a.v) == len(a.u) and len(a.gain) in (0, len(a.u))


def test_registry():
    assert set(CONTROLLERS) == {"smc", "smc-sat", "pt30", "linear"}
    for kind, cls in CONTROLLERS.items():
        assert cls.kind == kind


# --- validation ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kind", "params", "name"),
    [
        ("smc", {"alpha": -1.0}, "controller.alpha"),
        ("smc", {"beta": 0}, "controller.beta"),
        ("smc", {"beta": "big"}, "controller.beta"),
        ("smc", {"eta": [8.0, -1.0]}, "controller.eta"),
        ("smc", {"eta": [8.0]}, "controller.eta"),
        ("smc", {"eta": [[1.0, 0.0], [0.0, -2.0]]}, "controller.eta"),
        ("smc", {"C": [[1.0, 0.0, 1.0, 0.0], [2.0, 0.0, 2.0, 0.0]]}, "controller.C"),
        ("smc", {"C": [[1.0, 0.0], [2.0]]}, "controller.C"),
        ("smc", {"C": [[1.0, float("nan"), 1.0, 0.0], [0.0, 1.0, 0.0, 1.0]]}, "controller.C[0][1]"),
        ("smc", {"gain": {"mode": "constant", "k": [1.0, 2.0, 3.0]}}, "controller.gain.k"),
        ("smc", {"gain": {"mode": "constant", "k": [1.0, 0.0]}}, "controller.gain.k[1]"),
        ("smc", {"gain": {"mode": "adaptive"}}, "controller.gain.mode"),
        ("smc", {"gain": {"mode": "online", "mu00": 1.0}}, "controller.gain.mu00"),
        ("smc", {"gain": {"mode": "online", "k": [1.0, 1.0]}}, "controller.gain.k"),
        ("smc", {"gain": {"mode": "online", "mu0": 0.0}}, "controller.gain.mu0"),
        ("smc", {"gain": 3.0}, "controller.gain"),
        ("smc", {"alpah": 2.0}, "controller.alpah"),
        ("smc-sat", {"phi": 0.0}, "controller.phi"),
        ("smc", {"v_min": 0.0}, "controller.v_min"),
        ("smc", {"delta": -0.1}, "controller.delta"),
        ("pt30", {"T": 0.0}, "controller.T"),
        ("pt30", {"Kpp": 1.0}, "controller.Kpp"),
        ("linear", {"gain": "x"}, "controller.gain"),
        ("linear", {"gian": 1.0}, "controller.gian"),
    ],
)
def test_validate_names_the_parameter(kind, params, name):
    with pytest.raises(ValueError) as exc:
        CONTROLLERS[kind].validate(params)
    msg = str(exc.value)
    assert msg.startswith(name + ":"), msg


def test_validate_reports_the_value_and_known_names():
    with pytest.raises(ValueError, match=r"controller\.alpha: must be > 0 \(got -1\.5\)"):
        CONTROLLERS["smc"].validate({"alpha": -1.5})
    with pytest.raises(ValueError, match=r"known: C, alpha, beta, delta, eta, gain, phi, v_min"):
        CONTROLLERS["smc"].validate({"alpah": 2.0})


def test_one_table_may_carry_several_kinds_parameters():
    """A variant or --controller switches the kind of a scenario whose table holds other kinds' keys."""
    CONTROLLERS["pt30"].validate({"alpha": 2.0, "C": PAPER_C, "Kp": 2.0})
    CONTROLLERS["smc"].validate({"alpha": 2.0, "Kp": 2.0, "T": 1.0})
    CONTROLLERS["linear"].validate({"c": 1.0, "gain": 2.0})


def test_plant_model_checks():
    with pytest.raises(ValueError, match="linear"):
        CONTROLLERS["linear"]({}, "wmr")
    with pytest.raises(ValueError, match="controller.C"):
        CONTROLLERS["smc"]({"C": [[1.0, 0.0], [0.0, 1.0]]}, "wmr")
    ctrl = CONTROLLERS["smc"]({"C": [[1.0, 0.0], [0.0, 1.0]]}, "integrator")
    with pytest.raises(ValueError, match="controller.C"):
        ctrl(0.0, SelfState(1, (0.0,) * 4, (0.0,) * 4, ()), [])


# --- pt30 and linear ----------------------------------------------------------------------------


def test_pt30_mu():
    assert mu(0.0, 2.0, 3.0) == 1.0
    assert mu(1.0, 2.0, 3.0) == pytest.approx(8.0)
    assert mu(2.0, 2.0, 3.0) == math.inf
    assert mu_rate(0.0, 2.0, 3.0, 50.0) == pytest.approx(1.5)
    assert mu_rate(1.5, 2.0, 3.0, 50.0) == pytest.approx(6.0)  # q / (T - t)
    assert mu_rate(1.99, 2.0, 3.0, 50.0) == 50.0  # clipped near T
    assert mu_rate(2.0, 2.0, 3.0, 50.0) == 0.0  # held after T
    assert mu_rate(5.0, 2.0, 3.0, 50.0) == 0.0
    # mu'/mu is the log-derivative of mu
    t, eps = 0.7, 1e-6
    fd = (math.log(mu(t + eps, 2.0, 3.0)) - math.log(mu(t - eps, 2.0, 3.0))) / (2 * eps)
    assert fd == pytest.approx(mu_rate(t, 2.0, 3.0, 1e9), rel=1e-6)


def test_pt30_law_by_hand():
    p = {"c": 2.0, "b": 0.5, "Kp": 3.0, "Kv": 1.5, "T": 2.0, "q": 2.0, "mu_rate_max": 100.0}
    ctrl = PrescribedTimeController(p, "integrator")
    me, nbs = _example()
    # positions with offsets: sum_j a_ij (p_i - P_i - (p_j - P_j)) = (-0.5, 2); velocities: (0.1, -0.2)
    g = 2.0 + 0.5 * 2.0 / (2.0 - 1.0)
    out = ctrl(1.0, me, nbs)
    assert ctrl.gain(1.0) == pytest.approx(g) and out.gain == ()
    assert out.s == pytest.approx((3 * -0.5 + 1.5 * 0.1, 3 * 2.0 + 1.5 * -0.2))
    assert out.u == pytest.approx((-g * (3 * -0.5 + 1.5 * 0.1), -g * (3 * 2.0 + 1.5 * -0.2)))
    assert ctrl.gain(3.0) == pytest.approx(2.0)
    wmr_ctrl = PrescribedTimeController(p, "wmr")
    out_w = wmr_ctrl(1.0, me, nbs)
    assert out_w.u == pytest.approx(wmr.u_from_v(me.x, out.v, PT30_DEFAULTS["v_min"]))


def test_linear_by_hand():
    ctrl = CONTROLLERS["linear"]({"gain": 2.0}, "integrator")
    me = SelfState(1, (1.0, 2.0), (1.0, 2.0), (0.5, 0.0))
    nbs = [Neighbour(0, 1.0, (0.0, 0.0), (0.0, 0.0), 0.0, True), Neighbour(2, 0.5, (3.0, 1.0), (1.0, 0.0))]
    # q_i = (0.5, 2); q_0 = (0, 0); q_2 = (2, 1): sum a_ij (q_j - q_i) = (-0.5, -2) + 0.5*(1.5, -1)
    assert ctrl(0.0, me, nbs).u == pytest.approx((2 * (-0.5 + 0.75), 2 * (-2.0 - 0.5)))


def test_linear_consensus_converges_for_single_integrators():
    ctrls = {i: CONTROLLERS["linear"]({"gain": 1.0}, "integrator") for i in (1, 2, 3)}
    zs = [(6.0, 1.0), (5.1, 2.5), (5.0, 2.5), (4.9, 2.5)]
    for k in range(int(20.0 / H)):
        g = GRAPHS[(k // PERIOD_STEPS) % 4]
        us = {}
        for i in (1, 2, 3):
            nbs = [Neighbour(j, w, zs[j], (), 0.0, j == 0) for j, w in g.neighbours(i)]
            us[i] = ctrls[i](k * H, SelfState(i, zs[i], zs[i], ()), nbs).u
        zs = [zs[0]] + [tuple(a + H * b for a, b in zip(zs[i], us[i], strict=True)) for i in (1, 2, 3)]
    assert max(abs(zs[i][c] - zs[0][c]) for i in (1, 2, 3) for c in (0, 1)) < 1e-3


# --- closed loop, section 6 ---------------------------------------------------------------------


def test_closed_loop_paper_smc_reproduces_figure_3():
    paper = {"alpha": 2.0, "beta": 0.5, "eta": [8.0, 8.0], "C": PAPER_C, "delta": 0.02}  # k: our default
    ts, errs, outs = simulate("smc", paper)
    pos = position_error(ts, errs)
    assert pos[0] > 1.0  # the followers start 1.5 m away
    assert pos[ts >= 0.8].max() < 0.05  # inside +-0.05 within 0.8 s (paper: "about 0.6 s"), and stays
    assert pos[ts >= 3.0].max() < 0.03  # steady-state oscillation (paper: +-0.02)
    s_abs = np.array([[o.s for o in step] for step in outs])
    assert np.abs(s_abs[ts >= 3.0]).max() < 0.2  # the sliding surface is reached and kept


def test_closed_loop_smc_sat_and_formation():
    ts, errs, _ = simulate("smc-sat", {}, offsets=FORMATION)
    pos = position_error(ts, errs)
    assert pos[ts >= 1.0].max() < 0.05
    assert pos[ts >= 3.0].max() < 0.03


def test_closed_loop_with_a_turning_leader():
    ts, errs, _ = simulate("smc", {}, duration=6.0, leader_inputs=(0.0, 0.2))
    pos = position_error(ts, errs)
    assert pos[ts >= 0.8].max() < 0.05 and pos[ts >= 3.0].max() < 0.035


def test_closed_loop_pt30_is_slower_and_less_robust_than_smc():
    """Figures 8-10: ref. [30]'s protocol (double-integrator followers) against the SMCP."""
    ts, errs, _ = simulate("pt30", {}, follower_plant="double-integrator")
    pt = position_error(ts, errs)
    assert pt[ts >= 3.0].max() < 0.2  # it converges to a disturbance-limited band
    assert pt[np.searchsorted(ts, 0.8)] > 0.1  # but is far from the leader when the SMC is already there
    assert pt[ts >= 3.0].max() > 0.05  # and its steady state is worse than the SMC's +-0.03
