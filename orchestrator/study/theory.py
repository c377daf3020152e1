r"""The classical delay bound of first-order consensus, and the test of consensus the study uses.

Setting (``scenarios/delay-study.toml``): single-integrator agents ``z_i' = u_i``, a fixed leader
``z_0``, the linear protocol of :mod:`swarm.control.linear` with gain ``g`` and a uniform delay
``tau`` on every signal, the neighbours' states **and** the agent's own::

    u_i(t) = g sum_j a_ij (z_j(t - tau) - z_i(t - tau))          (j = 0: the leader's pinning link)

With the leader at rest, the errors ``e_i = z_i - z_0 - p_i`` obey ``e'(t) = -g L1 e(t - tau)``,
where ``L1`` is the follower block of the Laplacian of eq. (1) of the paper (the leader's
pinning weights ``a_i0`` on its diagonal). For an undirected follower graph ``L1`` is symmetric
and, when the leader reaches every follower, positive definite. Each mode ``lambda`` of ``g L1``
obeys ``x' = -lambda x(t - tau)``, which is asymptotically stable iff ``lambda tau < pi / 2``.
Hence the bound of Olfati-Saber & Murray (2004, "Consensus problems in networks of agents with
switching topology and time-delays", IEEE TAC 49(9), their result for a uniform delay on an
undirected graph)::

    tau* = pi / (2 lambda_max(g L1)).

On the emulator's step grid (``h``, zero-order hold, a delay of ``d = round(tau / h)`` steps) each
mode is ``x_{k+1} = x_k - a x_{k-d}`` with ``a = h lambda``, asymptotically stable iff
``0 < a < 2 cos(d pi / (2 d + 1))`` (Levin & May, 1976, "A note on difference-delay equations";
``tests/integration/test_theory.py`` checks it against the characteristic roots).
:func:`discrete_critical_steps` gives the largest stable ``d``; it tends to ``tau* / h - 1/2``, so the grid
shifts the bound by about half a step.

Delay on the neighbour links only (``self_delay = 0``): ``e' = -g D e(t) + g A e(t - tau)`` with
``D = diag(sum_j a_ij)`` (pinning included) and ``A`` the follower adjacency. This is a positive
(cooperative) delay system, asymptotically stable for **every** constant delay iff the delay-free
matrix ``-g (D - A) = -g L1`` is Hurwitz (Haddad & Chellaboina, 2004, "Stability theory for
nonnegative and compartmental dynamical systems with time delay"): consensus is
delay-independent. On the grid the same holds while ``h g D_ii <= 1`` (the update stays positive).

Test of consensus (:func:`error_growth_rate`): the envelope ``E(t) = max_i |e_i(t)|_inf`` is
compared over the last two windows of a quarter of the run each::

    gamma = ln(max E over [T - W, T] / max E over [T - 2W, T - W]) / W,       W = T / 4,

in 1/s. Asymptotic consensus is ``gamma < 0`` (decaying) or an envelope already at rounding level.
Because each window spans several periods of the critical mode (``2 pi / lambda_max = 4 tau*``
at the bound), the window maxima sample the envelope, and the sign of ``gamma`` is the sign of
the dominant root's real part.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from swarm.analysis.trajectory import Trajectory
from swarm.scenario.model import Scenario

ROUNDING_FLOOR = 1e-12  # an envelope below this (m) counts as converged whatever its trend


class TheoryError(ValueError):
    """The scenario is outside the setting of the classical bound; the message says why."""


@dataclass(frozen=True)
class Prediction:
    """The delay bound of a first-order consensus scenario."""

    l1: np.ndarray  # g L1 (followers, pinning weights on the diagonal)
    eigenvalues: np.ndarray  # ascending
    tau_star: float  # pi / (2 lambda_max), Olfati-Saber & Murray (2004)
    h: float
    d_star: int  # the largest stable delay in whole steps (Levin & May)

    @property
    def lambda_max(self) -> float:
        return float(self.eigenvalues[-1])

    @property
    def tau_discrete(self) -> tuple[float, float]:
        """``(d* h, (d* + 1) h)``: the last stable and the first unstable delay on the grid."""
        return (self.d_star * self.h, (self.d_star + 1) * self.h)


def consensus_matrix(scenario: Scenario) -> np.ndarray:
    """``g L1`` of a linear-consensus scenario with one undirected follower graph (else TheoryError)."""
    if scenario.controller.kind != "linear":
        raise TheoryError(f"the bound is for the linear protocol, the scenario runs {scenario.controller.kind!r}")
    not_integrators = [a.id for a in scenario.agents if a.plant.model != "integrator" or len(a.plant.outputs) != 2]
    if not_integrators:
        raise TheoryError(f"agents {not_integrators} are not single integrators (plant single-integrator)")
    if scenario.radio is not None:
        raise TheoryError("the bound is for a fixed graph; a radio scenario's graph follows the positions")
    blocks = {g.name: g.blocks()[0] for g in scenario.graphs}
    first = next(iter(blocks.values()))
    if any(not np.array_equal(b, first) for b in blocks.values()):
        raise TheoryError("the bound is for a fixed graph; the scenario switches between different ones")
    if not np.allclose(first, first.T):
        raise TheoryError("the follower graph is directed; the bound pi/(2 lambda_max) is for undirected graphs")
    gain = float(scenario.controller.params.get("gain", 1.0))
    return gain * first


def discrete_critical_steps(lambdas: np.ndarray, h: float) -> int:
    """The largest ``d`` for which every ``x_{k+1} = x_k - h lambda x_{k-d}`` is asymptotically stable.

    Levin & May (1976): stable iff ``0 < h lambda < 2 cos(d pi / (2 d + 1))``; the right-hand
    side decreases in ``d``. Returns -1 when even ``d = 0`` is unstable (``h lambda >= 2``).
    """
    a = h * float(np.max(lambdas))
    if a >= 2.0:
        return -1
    # 2 cos(d pi/(2d+1)) = 2 sin(pi/(2(2d+1))) > a  <=>  d < (pi / (2 asin(a/2)) - 1) / 2
    d = math.floor((math.pi / (2.0 * math.asin(a / 2.0)) - 1.0) / 2.0)
    while d >= 0 and not a < 2.0 * math.cos(d * math.pi / (2 * d + 1)):
        d -= 1
    while a < 2.0 * math.cos((d + 1) * math.pi / (2 * d + 3)):
        d += 1
    return d


def predict(scenario: Scenario) -> Prediction:
    """tau* of Olfati-Saber & Murray (2004) and the exact bound on the scenario's step grid."""
    l1 = consensus_matrix(scenario)
    eig = np.linalg.eigvalsh(l1)
    if eig[0] <= 0:
        raise TheoryError("g L1 is not positive definite: some follower is not reached by the leader")
    return Prediction(l1, eig, math.pi / (2.0 * float(eig[-1])), scenario.h, discrete_critical_steps(eig, scenario.h))


def neighbour_only_positive(scenario: Scenario) -> bool:
    """Whether the delay-independence argument holds on the grid: ``h g D_ii <= 1`` for every follower."""
    l1 = consensus_matrix(scenario)
    return bool(scenario.h * float(np.max(np.diag(l1))) <= 1.0)


# --- the consensus test ------------------------------------------------------------------------------


def error_envelope(traj: Trajectory) -> np.ndarray:
    """``E_k = max_i |z_i - z_0 - p_i|_inf`` over the followers (NaN where a sample is missing)."""
    mags = [np.abs(traj.z_errors(i)).max(axis=1) for i in traj.followers]
    return np.max(np.vstack(mags), axis=0) if mags else np.full(traj.n_steps, np.nan)


def error_growth_rate(traj: Trajectory, window: float = 0.25) -> float:
    """``gamma`` (1/s) of the module docstring; ``+inf`` if the envelope is not finite at the end.

    ``-inf`` when the envelope vanishes; NaN when the run is too short (fewer than 4 steps).
    """
    env = error_envelope(traj)
    n = env.size
    w = max(1, int(round(window * n)))
    if n < 4 or 2 * w > n:
        return math.nan
    last, before = env[n - w :], env[n - 2 * w : n - w]
    if not (np.isfinite(last).all() and np.isfinite(before).all()):
        return math.inf
    m2, m1 = float(last.max()), float(before.max())
    if m2 <= ROUNDING_FLOOR:
        return -math.inf
    if m1 <= 0.0:
        return math.inf
    return math.log(m2 / m1) / (w * traj.h)


def decays(gamma: float) -> bool:
    """Asymptotic consensus for a growth rate ``gamma``: the envelope decays (or is at rounding level)."""
    return bool(gamma < 0.0)


def decaying(traj: Trajectory) -> bool:
    """Asymptotic consensus: the error envelope decays (or is already at rounding level)."""
    return decays(error_growth_rate(traj))
