"""The paper's consensus sliding-mode control protocol (SMCP), and its boundary-layer variant.

Kinds ``smc`` (eq. 17 with ``sgn``) and ``smc-sat`` (``sat(S/phi)`` in place of ``sgn``).

Sliding variable, eq. (9) with the formation offsets of section 6 (``e_i = z_i - z_0 - p_i``)::

    S_i = C * sum_{j in N_i} a_ij ((z_i - p_i) - (z_j - p_j))        (j = 0, the leader, if a_i0 > 0)

Control, eq. (17)::

    v_i = -alpha * eta_i * S_i - beta * k_i * sgn(S_i) - g_i^+ f_i

``g_i^+ f_i = 0`` for the WMR in ``z`` coordinates (section 5.2: ``f = [z3, z4, 0, 0]`` lies in
the orthocomplement of ``g = [0; I]``) and for the chain-of-integrator plants (same structure; for
a single integrator ``f = 0``), so the term is dropped. For plant model ``wmr`` the plant input is
``u = [ua, uw]`` from eq. (30) applied to ``v_i`` (with the zero-speed guard ``v_min``, see
:mod:`swarm.wmr`); for ``integrator`` plants ``u = v_i``.

Switching gain ``k_i`` (``gain`` table):

- ``{mode = "constant", k = [k1, ..., km]}`` (or a number for all entries): ``k_i = diag(k)``.
- ``{mode = "online", mu0, lambda0_bar, lambda0, lipschitz}``: eqs. (20)-(21) evaluated every step
  with neighbour information only (Remark 3), ``z`` standing for the state ``x``::

      mu_i     = |a_i0| (lambda0_bar ||z_0|| + lambda0)          only when the leader is a neighbour
      mu'_i    = sum_{j=1..M} |l_ij| d̄_j = l_ii d̄_i + sum_{followers j in N_i} a_ij d̄_j
      mu_bar_i = sum_{j=1..M} lambda_j ||l_ij g_j^perp g_j^perp+|| ||z_j||
               = lipschitz * (l_ii ||z_i|| + sum_{followers j in N_i} a_ij ||z_j||)
      k_i      = (mu0 + (mu_i + mu'_i + mu_bar_i) ||C||) I_m                ||C|| = spectral norm

  (``g^perp g^perp+ = diag(I_{n-m}, 0)`` has norm 1 for the WMR and the double integrator, and
  ``mu_bar_i = 0`` when ``n = m``; ``l_ii = sum_j a_ij`` includes the leader's weight, eq. 1.)
  The ``d̄_j`` are the disturbance bounds carried by the states (Assumption 4), bounds of
  ``||d_j||`` in the plant's own coordinates, as in eq. (21).

Parameters and defaults (the paper's section 6 values where it gives them):

=============  ==========================================  =====================================
``alpha``      2.0                                         > 0, eq. (17)
``beta``       0.5                                         > 0, eq. (17) and Theorem 1
``eta``        ``[8, 8]``                                  list (diagonal) or m x m matrix, > 0
``C``          ``[[10, 0, 1, 0], [0, 8, 0, 1]]``           m x n, rank m (eq. 35)
``gain``       ``{mode = "constant", k = [25, 25]}``       see above; **our choice**, see below
``v_min``      0.05 m/s                                    zero-speed guard of eq. (30)
``delta``      0.02                                        L2 gain of Theorem 2 (``swarm check``)
``phi``        0.05                                        boundary layer of ``smc-sat``
=============  ==========================================  =====================================

``gamma = 1`` appears in the paper's parameter list (section 6) but nowhere in eq. (17); it is
not a parameter here.

Choice of the default ``k``. The paper only says that ``k_i`` "was designed to satisfy the
conditions in (20) and (21)" and gives no number. Evaluated literally at the initial states of
section 6, (20)-(21) ask for ``k_i`` of several hundred (the ``mu_bar`` term grows with the
distance of the robots from the origin of the coordinates, so the bound is not even invariant
under a shift of the origin; see ``swarm check``), which in a sampled loop at
``h = 1 ms`` only makes the switching term chatter harder. What the switching term has to dominate
on the sliding surface is the disturbance seen by ``S_i``: per component ``C1 d^1 + d'`` (eq. 34)
of about ``10 * 0.22 + 0.7 + 0.9 * 1.2 ~ 4`` for the paper's disturbances, summed over the
agent's row of the Laplacian. ``beta * k = 12.5`` (``k = 25``) dominates this with margin, and it
reproduces the paper's Figure 3 in our own simulation of section 6 (``tests/unit/test_control.py``:
RK4, h = 1 ms, leader with uF_d = omega_d = 0): the X-Y position errors enter +-0.05 at about
0.61 s (the paper: "about 0.6 s") and then oscillate within about +-0.026 (+-0.028 with the
FMU runner and the scenario's turning leader), the forced response of ``e1' = -C1 e1 + d1`` to
the unmatched 0.2-0.22 sin 5t (paper: +-0.02). A smaller ``k`` converges later (k = 10:
0.91 s), a larger one chatters more for little gain (k = 30: 0.58 s).
The literal online bound (``mode = "online"``) gives k ~ 270-800 on this data, whose chattering
in the sampled loop leaves position errors of about 0.1.

``mu0, lambda0_bar, lambda0, lipschitz`` default to 0.5, 1.0, 0.0, 1.0 (``lambda0_bar = 1``,
``lambda0 = 0`` bound ``||f_0||`` by ``||z_0||`` for a leader with constant speed; give
``lambda0`` = the bound of the leader's z-acceleration, eq. 33, otherwise). In ``constant`` mode
the same keys may be given; they are used only by ``swarm check`` to evaluate the bound (20).
"""

from __future__ import annotations

import math
import operator
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from swarm.control import _params as P
from swarm.control.base import ControlOutput, Neighbour, SelfState, local_error
from swarm.wmr import V_MIN_DEFAULT, u_from_v

DEFAULT_C = ((10.0, 0.0, 1.0, 0.0), (0.0, 8.0, 0.0, 1.0))
DEFAULT_K = 25.0
ONLINE_DEFAULTS = {"mu0": 0.5, "lambda0_bar": 1.0, "lambda0": 0.0, "lipschitz": 1.0}
_SCALAR_KEYS = ("alpha", "beta", "v_min", "delta", "phi")
_KEYS = (*_SCALAR_KEYS, "eta", "C", "gain")
P.register_keys("smc", _KEYS)
P.register_keys("smc-sat", _KEYS)


@dataclass(frozen=True)
class SmcParams:
    """The validated parameters of the SMCP (numpy arrays; shared with :mod:`swarm.analysis.conditions`)."""

    alpha: float
    beta: float
    eta: np.ndarray
    C: np.ndarray
    gain_mode: str
    k: np.ndarray | None
    mu0: float
    lambda0_bar: float
    lambda0: float
    lipschitz: float
    v_min: float
    delta: float
    phi: float

    @property
    def m(self) -> int:
        return int(self.C.shape[0])

    @property
    def n(self) -> int:
        return int(self.C.shape[1])

    @property
    def c_norm(self) -> float:
        """``||C||``, the spectral norm used by eq. (20)."""
        return float(np.linalg.norm(self.C, 2))


def parse_params(params: Mapping[str, Any], kind: str = "smc") -> SmcParams:
    """Validate the ``[controller]`` table of an SMC kind and fill in the defaults."""
    P.reject_unknown(params, _KEYS, kind)
    alpha = P.number(params, "alpha", 2.0, positive=True)
    beta = P.number(params, "beta", 0.5, positive=True)
    v_min = P.number(params, "v_min", V_MIN_DEFAULT, positive=True)
    delta = P.number(params, "delta", 0.02, positive=True)
    phi = P.number(params, "phi", 0.05, positive=True)
    c_mat = P.matrix(params["C"], "C") if "C" in params else np.array(DEFAULT_C)
    m, n = c_mat.shape
    if m > n:
        raise P.fail("C", f"must be m x n with m <= n (m inputs, n states), is {m}x{n}", params.get("C"))
    rank = int(np.linalg.matrix_rank(c_mat))
    if rank != m:
        raise P.fail("C", f"must have full row rank m = {m}, has rank {rank}", params.get("C"))
    eta = P.positive_definite(params.get("eta", [8.0] * m), "eta", m)

    gain = params.get("gain", {"mode": "constant", "k": [DEFAULT_K] * m})
    if not isinstance(gain, Mapping):
        raise P.fail("gain", 'must be a table {mode = "constant", k = [...]} or {mode = "online", ...}', gain)
    mode = gain.get("mode", "constant")
    if mode not in ("constant", "online"):
        raise P.fail("gain.mode", "must be 'constant' or 'online'", mode)
    allowed = (*ONLINE_DEFAULTS, "mode") + (("k",) if mode == "constant" else ())
    P.reject_unknown(gain, allowed, kind, prefix="gain.")
    bound = {
        "mu0": P.number(gain, "mu0", ONLINE_DEFAULTS["mu0"], positive=True, prefix="gain."),
        "lambda0_bar": P.number(gain, "lambda0_bar", ONLINE_DEFAULTS["lambda0_bar"], non_negative=True, prefix="gain."),
        "lambda0": P.number(gain, "lambda0", ONLINE_DEFAULTS["lambda0"], non_negative=True, prefix="gain."),
        "lipschitz": P.number(gain, "lipschitz", ONLINE_DEFAULTS["lipschitz"], non_negative=True, prefix="gain."),
    }
    k = None
    if mode == "constant":
        raw_k = gain.get("k", DEFAULT_K)
        if isinstance(raw_k, int | float) and not isinstance(raw_k, bool):
            k = np.full(m, P.as_number(raw_k, "gain.k", positive=True))
        else:
            k = P.vector(raw_k, "gain.k", positive=True)
            if k.size != m:
                raise P.fail("gain.k", f"must have m = {m} entries (rows of C), has {k.size}", raw_k)
    return SmcParams(
        alpha,
        beta,
        eta,
        c_mat,
        mode,
        k,
        bound["mu0"],
        bound["lambda0_bar"],
        bound["lambda0"],
        bound["lipschitz"],
        v_min,
        delta,
        phi,
    )


class SlidingModeController:
    """Eq. (17) with ``sgn``: the paper's SMCP (kind ``smc``)."""

    kind: ClassVar[str] = "smc"

    @classmethod
    def validate(cls, params: Mapping[str, Any]) -> None:
        """Check names, types and section 4's constraints (``alpha, beta > 0``, ``eta > 0``, rank C = m)."""
        parse_params(params, cls.kind)

    def __init__(self, params: Mapping[str, Any], plant_model: str) -> None:
        p = parse_params(params, self.kind)
        if plant_model not in ("wmr", "integrator"):
            raise ValueError(f"controller: plant model must be 'wmr' or 'integrator' (got {plant_model!r})")
        if plant_model == "wmr" and p.C.shape != (2, 4):
            raise P.fail("C", f"must be 2x4 for a WMR (z has 4 entries, u has 2), is {p.C.shape[0]}x{p.C.shape[1]}")
        self.params = p
        self.plant_model = plant_model
        self._wmr = plant_model == "wmr"
        self._m, self._n = p.m, p.n
        self._c = P.as_tuple_matrix(p.C)
        self._eta = P.as_tuple_matrix(p.eta)
        self._eta_diag = bool(np.count_nonzero(p.eta - np.diag(np.diag(p.eta))) == 0)
        self._eta_d = tuple(float(v) for v in np.diag(p.eta))
        self._alpha, self._beta, self._v_min, self._phi = p.alpha, p.beta, p.v_min, p.phi
        self._k = tuple(float(v) for v in p.k) if p.k is not None else None
        self._c_norm = p.c_norm
        self._has_drift = p.n > p.m  # mu_bar_i of eq. (21) vanishes when g is square (f = 0)

    # -- pieces, public for tests and telemetry ------------------------------------------------

    def sliding_variable(self, me: SelfState, neighbours: Sequence[Neighbour]) -> tuple[float, ...]:
        """Eq. (9) with formation offsets: ``S_i = C sum_j a_ij ((z_i - p_i) - (z_j - p_j))``."""
        n = self._n
        zi = me.z
        if len(zi) != n:
            raise ValueError(
                f"controller.C: has {n} columns but agent {me.id}'s consensus state z has {len(zi)} entries"
            )
        w = local_error(me, neighbours)
        return tuple([sum(map(operator.mul, row, w)) for row in self._c])  # eq. (9)

    def gain_terms(self, me: SelfState, neighbours: Sequence[Neighbour]) -> tuple[float, float, float]:
        """``(mu_i, mu'_i, mu_bar_i)`` of eq. (21) from the neighbours' states (``z`` for ``x``)."""
        p = self.params
        mu_leader = 0.0
        l_ii = 0.0
        mu_d = 0.0
        mu_f = 0.0
        for nb in neighbours:
            a = nb.weight
            l_ii += a
            if nb.is_leader:
                z0_norm = math.sqrt(sum(c * c for c in nb.z))
                mu_leader += abs(a) * (p.lambda0_bar * z0_norm + p.lambda0)  # eq. (21), mu_i
            else:
                mu_d += abs(a) * nb.d_bound  # eq. (21), mu'_i, j != i (|l_ij| = a_ij)
                if self._has_drift:
                    mu_f += abs(a) * math.sqrt(sum(c * c for c in nb.z))  # eq. (21), mu_bar_i, j != i
        mu_d += l_ii * me.d_bound  # eq. (21), mu'_i, j = i
        if self._has_drift:
            mu_f = p.lipschitz * (mu_f + l_ii * math.sqrt(sum(c * c for c in me.z)))  # eq. (21), mu_bar_i
        return mu_leader, mu_d, mu_f

    def online_gain(self, me: SelfState, neighbours: Sequence[Neighbour]) -> float:
        """The scalar of ``k_i = (mu0 + (mu_i + mu'_i + mu_bar_i) ||C||) I_m``, eqs. (20)-(21)."""
        mu_leader, mu_d, mu_f = self.gain_terms(me, neighbours)
        return self.params.mu0 + (mu_leader + mu_d + mu_f) * self._c_norm  # eq. (20)

    def switching(self, s: Sequence[float]) -> tuple[float, ...]:
        """``sgn(S_i)`` componentwise (``sgn(0) = 0``), eq. (17)."""
        return tuple([1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0) for v in s])

    # -- the control law ---------------------------------------------------------------------

    def __call__(self, t: float, me: SelfState, neighbours: Sequence[Neighbour]) -> ControlOutput:
        s = self.sliding_variable(me, neighbours)
        k = self._k if self._k is not None else (self.online_gain(me, neighbours),) * self._m
        sw = self.switching(s)
        m = self._m
        if self._eta_diag:
            eta_s = list(map(operator.mul, self._eta_d, s))
        else:
            eta_s = [sum(map(operator.mul, row, s)) for row in self._eta]
        alpha, beta = self._alpha, self._beta
        v = tuple([-alpha * eta_s[r] - beta * k[r] * sw[r] for r in range(m)])  # eq. (17), g^+ f = 0
        u = u_from_v(me.x, v, self._v_min) if self._wmr else v  # eq. (30) for a WMR
        return ControlOutput(u=u, s=s, v=v, gain=k)


class SaturatedSlidingModeController(SlidingModeController):
    """Eq. (17) with the boundary layer ``sat(S_i / phi)`` in place of ``sgn(S_i)`` (kind ``smc-sat``).

    ``sat(y) = min(1, max(-1, y))`` componentwise: outside the layer ``|S_i,r| > phi`` it equals
    ``sgn``; inside it is linear, which removes the chattering at the price of an ``O(phi)``
    residual band around the surface.
    """

    kind: ClassVar[str] = "smc-sat"

    def switching(self, s: Sequence[float]) -> tuple[float, ...]:
        inv = 1.0 / self._phi
        return tuple([min(1.0, max(-1.0, v * inv)) for v in s])
