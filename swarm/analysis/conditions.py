"""``swarm check``: the paper's own design conditions, evaluated for a scenario.

Each condition gives a :class:`Finding` (name, whether it holds, a one-line explanation with the
numbers). The conditions, in the paper's order:

- **Assumption 6** (per graph): a directed spanning tree rooted at the leader.
- **Theorem 1, graph condition** (per graph): ``L1 ⊗ I_m > beta^-1 I_mM``, i.e.
  ``lambda_min(L1) > 1/beta``. The paper treats ``L1`` as symmetric; for a non-symmetric ``L1``
  the quadratic form only sees the symmetric part ``(L1 + L1^T)/2``, whose smallest eigenvalue is
  reported.
- **C g_i > 0** (section 3): the sliding-surface parameter must make ``C g_i`` positive definite
  (``g_i = [0; I_m]`` for the WMR in ``z`` coordinates and the double integrator, ``I_m`` for a
  single integrator), so ``C2`` of ``C = [C1, C2]``.
- **Theorem 1, gain condition** (per graph and follower): ``k_i >= mu0 + (mu_i + mu'_i +
  mu_bar_i) ||C||`` of eqs. (20)-(21) **evaluated at the initial states** (the bound depends on
  the states ``||x_j||`` and so changes along the run), against the configured constant ``k_i``.
  It uses the same code as the controller's ``online`` gain mode.
- **Theorem 2, LMI (37)**: ``[[-C1^T P - P C1 + I, P], [P, -delta^2 I]] < 0`` for some
  ``P = P^T > 0``. By the Schur complement it is ``A^T P + P A + I + delta^-2 P^2 < 0`` with
  ``A = -C1``: the bounded-real lemma for ``e1' = A e1 + d1`` with output ``e1`` (eq. 36). Hence
  it is feasible iff ``A`` is Hurwitz and ``||(sI + C1)^-1||_inf < delta``. The H-infinity norm is
  computed exactly (to 1e-10 relative) by bisection with the Hamiltonian test; when feasible a
  certificate ``P`` is built from the Riccati equation ``A^T P + P A + P^2 / delta^2 + (1 + eps) I
  = 0`` and the LMI is verified numerically; when infeasible the infimum of the feasible
  ``delta`` is reported. If ``C2 != I`` the reduced dynamics are ``e1' = -C2^-1 C1 e1 + d1`` and
  ``C2^-1 C1`` takes the place of ``C1``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from swarm.control.base import Neighbour, SelfState
from swarm.control.smc import SlidingModeController, SmcParams, parse_params
from swarm.network.graphs import Graph
from swarm.scenario.model import AgentSpec, Scenario, to_consensus

SMC_KINDS = ("smc", "smc-sat")


@dataclass(frozen=True)
class Finding:
    """One checked condition."""

    name: str
    ok: bool
    detail: str


# --- H-infinity norm and LMI (37) ---------------------------------------------------------------


def _has_imaginary_eigenvalue(h: np.ndarray, tol: float = 1e-8) -> bool:
    eig = np.linalg.eigvals(h)
    return bool(np.any(np.abs(eig.real) <= tol * (1.0 + np.abs(eig))))


def hinf_norm(a: np.ndarray, b: np.ndarray, c: np.ndarray, rtol: float = 1e-10) -> float:
    """``||C (sI - A)^-1 B||_inf`` for a Hurwitz ``A`` (``D = 0``), by Hamiltonian bisection.

    ``gamma > ||G||_inf`` iff ``H(gamma) = [[A, B B^T / gamma^2], [-C^T C, -A^T]]`` has no
    eigenvalue on the imaginary axis. The bracket starts from the largest singular value of
    ``G(j omega)`` on a frequency grid (a lower bound).
    """
    a, b, c = (np.atleast_2d(np.asarray(v, dtype=float)) for v in (a, b, c))
    if np.max(np.linalg.eigvals(a).real) >= 0:
        return math.inf
    n = a.shape[0]
    poles = np.abs(np.linalg.eigvals(a))
    grid = np.concatenate(([0.0], np.logspace(np.log10(poles.min()) - 3, np.log10(poles.max()) + 3, 400)))
    eye = np.eye(n)
    lower = max(float(np.linalg.norm(c @ np.linalg.solve(1j * w * eye - a, b), 2)) for w in grid)
    if lower == 0.0:
        return 0.0

    def below(gamma: float) -> bool:  # is ||G|| < gamma ?
        ham = np.block([[a, b @ b.T / gamma**2], [-c.T @ c, -a.T]])
        return not _has_imaginary_eigenvalue(ham)

    upper = lower * 2.0
    while not below(upper):
        lower, upper = upper, upper * 2.0
    while upper - lower > rtol * upper:
        mid = 0.5 * (lower + upper)
        if below(mid):
            upper = mid
        else:
            lower = mid
    return upper


@dataclass(frozen=True)
class LmiResult:
    """LMI (37) for one ``C1`` and ``delta``."""

    feasible: bool
    hurwitz: bool
    gain: float  # ||(sI + C1)^-1||_inf; the infimum of the feasible delta
    delta: float
    P: np.ndarray | None = None
    lmi_max_eig: float | None = None  # largest eigenvalue of the LMI matrix at P (< 0)
    p_min_eig: float | None = None  # smallest eigenvalue of P (> 0)


def lmi37_matrix(c1: np.ndarray, p: np.ndarray, delta: float) -> np.ndarray:
    """The matrix of LMI (37): ``[[-C1^T P - P C1 + I, P], [P, -delta^2 I]]``."""
    k = c1.shape[0]
    eye = np.eye(k)
    return np.block([[-c1.T @ p - p @ c1 + eye, p], [p, -(delta**2) * eye]])  # eq. (37)


def lmi37(c1: np.ndarray, delta: float) -> LmiResult:
    """Decide LMI (37) exactly (bounded-real lemma) and, when feasible, exhibit and verify ``P``."""
    c1 = np.atleast_2d(np.asarray(c1, dtype=float))
    k = c1.shape[0]
    a = -c1
    eye = np.eye(k)
    hurwitz = bool(np.max(np.linalg.eigvals(a).real) < 0)
    if not hurwitz:
        return LmiResult(False, False, math.inf, delta)
    gain = hinf_norm(a, eye, eye)
    if not gain < delta:
        return LmiResult(False, True, gain, delta)
    # Riccati A^T P + P A + P R P + Q = 0, R = I/delta^2, Q = (1+eps) I with sqrt(1+eps) gain < delta:
    q_scale = 0.5 * (1.0 + (delta / gain) ** 2) if gain > 0 else 2.0
    ham = np.block([[a, eye / delta**2], [-q_scale * eye, -a.T]])
    _, z, _ = scipy.linalg.schur(ham, sort="lhp")
    p = z[k:, :k] @ np.linalg.inv(z[:k, :k])
    p = 0.5 * (p + p.T)
    lmi_max = float(np.linalg.eigvalsh(lmi37_matrix(c1, p, delta)).max())
    p_min = float(np.linalg.eigvalsh(p).min())
    return LmiResult(lmi_max < 0 and p_min > 0, True, gain, delta, p, lmi_max, p_min)


# --- the scenario's conditions ------------------------------------------------------------------


def _offset(agent: AgentSpec, n: int) -> tuple[float, ...]:
    return tuple(agent.offset) if agent.offset else (0.0,) * n


def _fmt(values: Iterable[float]) -> str:
    return "[" + ", ".join(f"{v:.4g}" for v in values) + "]"


def _graph_findings(graph: Graph, beta: float | None) -> list[Finding]:
    out = []
    missing = graph.unreached_followers()
    out.append(
        Finding(
            f"Assumption 6 [{graph.name}]",
            not missing,
            "directed spanning tree rooted at the leader"
            if not missing
            else f"followers {missing} are not reachable from the leader (agent 0)",
        )
    )
    if beta is not None:
        l1, _ = graph.blocks()
        sym = 0.5 * (l1 + l1.T)
        lam = float(np.linalg.eigvalsh(sym).min())
        which = "L1" if np.array_equal(l1, l1.T) else "the symmetric part of L1 (L1 is not symmetric)"
        out.append(
            Finding(
                f"Theorem 1 graph condition [{graph.name}]",
                lam > 1.0 / beta,
                f"L1 ⊗ I_m > beta^-1 I: lambda_min of {which} = {lam:.4g} "
                f"{'>' if lam > 1.0 / beta else '<='} 1/beta = {1.0 / beta:.4g}",
            )
        )
    return out


def _cg_finding(p: SmcParams) -> Finding:
    m, n = p.m, p.n
    if n == 2 * m:
        cg = p.C[:, m:]
        what = "C g_i = C2 (g_i = [0; I_m])"
    elif n == m:
        cg = p.C
        what = "C g_i = C (g_i = I_m)"
    else:
        return Finding(
            "C g_i > 0 (section 3)", True, f"not evaluated: C is {m}x{n}, the built-in plants have n = m or n = 2m"
        )
    lam = float(np.linalg.eigvalsh(0.5 * (cg + cg.T)).min())
    return Finding("C g_i > 0 (section 3)", lam > 0, f"{what}: smallest eigenvalue of its symmetric part {lam:.4g}")


def _gain_findings(scenario: Scenario, p: SmcParams, params: dict) -> list[Finding]:
    """Eqs. (20)-(21) at the initial states, per graph and follower, with the controller's own code."""
    online = dict(params)
    gain_table = dict(online.get("gain", {}))
    gain_table.pop("k", None)
    gain_table["mode"] = "online"
    online["gain"] = gain_table
    model = scenario.followers[0].plant.model
    ctrl = SlidingModeController(online, model)
    n = p.n
    zs = [to_consensus(a.plant.model, a.initial) for a in scenario.agents]
    bounds = [a.disturbance_bound() for a in scenario.agents]
    used = (
        f"; with mu0 = {p.mu0:g}, lambda0_bar = {p.lambda0_bar:g}, lambda0 = {p.lambda0:g}, "
        f"lipschitz = {p.lipschitz:g}, ||C|| = {p.c_norm:.4g}, z for x, d̄_j = bound of ||d_j||"
    )
    out: list[Finding] = []
    for graph in scenario.graphs:
        for agent in scenario.followers:
            i = agent.id
            me = SelfState(i, tuple(agent.initial), zs[i], _offset(agent, n), bounds[i])
            nbs = [
                Neighbour(j, w, zs[j], _offset(scenario.agents[j], n), bounds[j], j == 0)
                for j, w in graph.neighbours(i)
            ]
            need = ctrl.online_gain(me, nbs)
            mu_l, mu_d, mu_f = ctrl.gain_terms(me, nbs)
            terms = f"mu_i = {mu_l:.4g}, mu'_i = {mu_d:.4g}, mu_bar_i = {mu_f:.4g}"
            name = f"Theorem 1 gain bound (20)-(21) [{graph.name}, follower {i}]"
            if p.gain_mode == "online":
                ok, text = True, f"online gain: k_i = {need:.4g} I at the initial states ({terms})"
            else:
                assert p.k is not None  # a constant gain mode has its k (swarm.control.smc)
                ok = float(np.min(p.k)) >= need
                text = (
                    f"at the initial states k_i >= {need:.4g} I is required ({terms}); configured "
                    f"k = {_fmt(p.k)} {'meets' if ok else 'does not meet'} it"
                )
            out.append(Finding(name, ok, text + ("" if out else used)))
    return out


def _lmi_finding(p: SmcParams) -> Finding:
    m, n = p.m, p.n
    name = f"Theorem 2 LMI (37), delta = {p.delta:g}"
    if n != 2 * m:
        return Finding(name, True, f"not applicable: C is {m}x{n}; eq. (36) needs n = 2m (positions, velocities)")
    c1, c2 = p.C[:, :m], p.C[:, m:]
    note = ""
    if not np.allclose(c2, np.eye(m)):
        c1 = np.linalg.solve(c2, c1)
        note = " (C2 != I: C2^-1 C1 in place of C1)"
    res = lmi37(c1, p.delta)
    c1_text = _fmt(np.diag(c1)) if np.allclose(c1, np.diag(np.diag(c1))) else str(c1.tolist())
    what = f"C1 = {'diag' if c1_text.startswith('[') else ''}{c1_text}{note}"
    if not res.hurwitz:
        return Finding(name, False, f"{what}: -C1 is not Hurwitz, infeasible for every delta")
    if not res.feasible:
        return Finding(
            name,
            False,
            f"{what}: infeasible; the L2 gain from d1 to e1 of eq. (36) is "
            f"||(sI + C1)^-1||_inf = {res.gain:.6g} >= delta; feasible for every delta > "
            f"{res.gain:.6g}",
        )
    assert res.P is not None  # a feasible result exhibits its P
    return Finding(
        name,
        True,
        f"{what}: feasible (||(sI + C1)^-1||_inf = {res.gain:.6g} < delta); P = "
        f"{np.round(res.P, 6).tolist()} has min eigenvalue {res.p_min_eig:.4g}, the LMI matrix "
        f"has max eigenvalue {res.lmi_max_eig:.4g} < 0",
    )


def check(scenario: Scenario) -> list[Finding]:
    """The paper's design conditions for ``scenario`` (see the module docstring)."""
    kind = scenario.controller.kind
    params = dict(scenario.controller.params)
    smc = kind in SMC_KINDS
    p = parse_params(params, kind) if smc else None
    findings: list[Finding] = []
    for graph in scenario.graphs:
        findings.extend(_graph_findings(graph, p.beta if p is not None else None))
    if p is None:
        findings.append(
            Finding(
                f"controller {kind!r}", True, "Theorems 1-2 are conditions of the SMCP (smc, smc-sat); not evaluated"
            )
        )
        return findings
    findings.append(_cg_finding(p))
    findings.extend(_gain_findings(scenario, p, params))
    findings.append(_lmi_finding(p))
    return findings


def format_report(findings: Sequence[Finding]) -> str:
    """A plain-text report: one line per finding, then a summary."""
    width = max((len(f.name) for f in findings), default=0)
    lines = [f"{'ok  ' if f.ok else 'FAIL'}  {f.name:<{width}}  {f.detail}" for f in findings]
    failed = sum(not f.ok for f in findings)
    lines.append(
        f"{len(findings) - failed} of {len(findings)} conditions hold" + (f"; {failed} do not" if failed else "")
    )
    return "\n".join(lines)
