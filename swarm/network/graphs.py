"""Communication graphs of the leader-follower swarm (section 2.1 of the paper).

Agents are numbered ``0..M``: agent 0 is the leader (the paper's node M+1, labelled 0 in its
section 6), agents ``1..M`` are the followers. A graph is stored as its weighted adjacency matrix
``A`` of shape ``(M+1, M+1)`` with ``A[i, j] = a_ij > 0`` when agent ``i`` receives information
from agent ``j`` (edge ``(i, j)`` in the paper's convention). The leader receives from nobody, so
row 0 is zero and the Laplacian has the block form of eq. (1)::

    L = [[L1, L2],
         [0,  0 ]]        L1 in R^{MxM} (followers), L2 in R^{Mx1} (links to the leader)

in the paper's ordering (followers first, leader last).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np


class GraphError(ValueError):
    """A graph that is malformed or violates the paper's assumptions."""


@dataclass(frozen=True, eq=False)
class Graph:
    """One topology G_sigma of the switching set, as a weighted adjacency matrix."""

    name: str
    adjacency: np.ndarray
    _rows: tuple[tuple[tuple[int, float], ...], ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        a = np.asarray(self.adjacency, dtype=float)
        if a.ndim != 2 or a.shape[0] != a.shape[1]:
            raise GraphError(f"graph {self.name}: adjacency must be square, got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise GraphError(f"graph {self.name}: adjacency has a non-finite weight")
        if np.any(a < 0):
            i, j = map(int, np.argwhere(a < 0)[0])
            raise GraphError(f"graph {self.name}: negative weight a[{i},{j}] = {a[i, j]}")
        if np.any(np.diag(a) != 0):
            i = int(np.flatnonzero(np.diag(a))[0])
            raise GraphError(f"graph {self.name}: self-loop on agent {i}")
        if np.any(a[0] != 0):
            j = int(np.flatnonzero(a[0])[0])
            raise GraphError(f"graph {self.name}: the leader (agent 0) must not receive, but a[0,{j}] > 0")
        a.setflags(write=False)
        object.__setattr__(self, "adjacency", a)
        rows = tuple(tuple((int(j), float(a[i, j])) for j in np.flatnonzero(a[i])) for i in range(a.shape[0]))
        object.__setattr__(self, "_rows", rows)

    @property
    def n_agents(self) -> int:
        """Number of agents including the leader (M + 1)."""
        return int(self.adjacency.shape[0])

    def neighbours(self, i: int) -> tuple[tuple[int, float], ...]:
        """``((j, a_ij), ...)`` of the agents ``i`` receives from, sorted by ``j`` (the set N_i)."""
        return self._rows[i]

    def laplacian(self) -> np.ndarray:
        """The full Laplacian with ``l_ii = sum_j a_ij`` and ``l_ij = -a_ij``, agent 0 first."""
        a = self.adjacency
        return np.diag(a.sum(axis=1)) - a

    def blocks(self) -> tuple[np.ndarray, np.ndarray]:
        """``(L1, L2)`` of eq. (1): follower block ``L1`` (MxM) and leader column ``L2`` (M,)."""
        lap = self.laplacian()
        return lap[1:, 1:].copy(), lap[1:, 0].copy()

    def unreached_followers(self) -> list[int]:
        """Followers with no directed path from the leader (empty iff Assumption 6 holds)."""
        reached = {0}
        queue = deque([0])
        while queue:
            j = queue.popleft()
            for i in np.flatnonzero(self.adjacency[:, j]):
                if int(i) not in reached:
                    reached.add(int(i))
                    queue.append(int(i))
        return [i for i in range(1, self.n_agents) if i not in reached]

    def has_spanning_tree(self) -> bool:
        """Assumption 6: a directed spanning tree rooted at the leader."""
        return not self.unreached_followers()

    def edges(self) -> list[tuple[int, int, float]]:
        """``[(i, j, a_ij)]``: ``i`` receives from ``j``."""
        return [(i, j, w) for i in range(self.n_agents) for j, w in self._rows[i]]

    def same_edges(self, other: Graph) -> bool:
        """Whether both graphs have the same weighted edges (names aside)."""
        return bool(np.array_equal(self.adjacency, other.adjacency))

    def without(self, agents: Iterable[int], name: str | None = None) -> Graph:
        """This graph with every edge to or from ``agents`` removed (agents out of the swarm)."""
        out = sorted(set(agents))
        if not out:
            return self
        a = self.adjacency.copy()
        a[out, :] = 0.0
        a[:, out] = 0.0
        return Graph(name or f"{self.name}-without-{'-'.join(map(str, out))}", a)

    def unreached_present(self, out: Iterable[int] = ()) -> list[int]:
        """Followers not out that no directed path from the leader reaches (Assumption 6 among
        the agents present; every follower when the leader itself is out)."""
        gone = set(out)
        return [i for i in self.unreached_followers() if i not in gone]


def from_edges(name: str, n_followers: int, edges: list[tuple[int, int, float]], undirected: bool) -> Graph:
    """Build a graph from ``(i, j, a_ij)`` triples (``i`` receives from ``j``).

    With ``undirected`` every follower-follower edge is mirrored; edges from the leader never are
    (the leader receives from nobody).
    """
    n = n_followers + 1
    a = np.zeros((n, n))
    for i, j, w in edges:
        for idx in (i, j):
            if not (0 <= idx < n):
                raise GraphError(f"graph {name}: edge ({i}, {j}) names agent {idx}, agents are 0..{n - 1}")
        a[i, j] = w
        if undirected and i != 0 and j != 0:
            a[j, i] = w
    return Graph(name, a)


def from_laplacian_blocks(name: str, l1: np.ndarray, l2: np.ndarray) -> Graph:
    """Build a graph from the blocks ``L1`` (MxM) and ``L2`` (M,) of eq. (1)."""
    l1 = np.asarray(l1, dtype=float)
    l2 = np.asarray(l2, dtype=float).reshape(-1)
    if l1.ndim != 2 or l1.shape[0] != l1.shape[1]:
        raise GraphError(f"graph {name}: L1 must be square, got shape {l1.shape}")
    m = l1.shape[0]
    if l2.shape != (m,):
        raise GraphError(f"graph {name}: L2 must have {m} entries to match L1, got {l2.size}")
    off = l1 - np.diag(np.diag(l1))
    if np.any(off > 0) or np.any(l2 > 0):
        raise GraphError(f"graph {name}: off-diagonal Laplacian entries must be <= 0")
    row_sums = np.diag(l1) + off.sum(axis=1) + l2
    if not np.allclose(row_sums, 0.0, atol=1e-9):
        bad = int(np.flatnonzero(~np.isclose(row_sums, 0.0, atol=1e-9))[0])
        raise GraphError(
            f"graph {name}: row {bad + 1} of [L1 L2] sums to {row_sums[bad]:g}, a Laplacian row sums to 0 (eq. 7)"
        )
    a = np.zeros((m + 1, m + 1))
    a[1:, 1:] = -off
    a[1:, 0] = -l2
    return Graph(name, a)


# --- generated topologies for any number of followers -------------------------------------------


def line(n_followers: int, name: str = "line") -> Graph:
    """Leader -> 1 -> 2 -> ... -> M, undirected among followers."""
    edges = [(1, 0, 1.0)] + [(i + 1, i, 1.0) for i in range(1, n_followers)]
    return from_edges(name, n_followers, edges, undirected=True)


def ring(n_followers: int, pinned: tuple[int, ...] = (1,), name: str = "ring") -> Graph:
    """Followers on an undirected ring, the leader pinning the followers in ``pinned``."""
    m = n_followers
    edges = [(p, 0, 1.0) for p in pinned]
    if m >= 2:
        edges += [(i, i % m + 1, 1.0) for i in range(1, m + (1 if m > 2 else 0))]
    return from_edges(name, m, edges, undirected=True)


def star(n_followers: int, hub: int = 1, name: str = "star") -> Graph:
    """The leader pins the hub follower, which is linked to every other follower."""
    edges = [(hub, 0, 1.0)] + [(i, hub, 1.0) for i in range(1, n_followers + 1) if i != hub]
    return from_edges(name, n_followers, edges, undirected=True)


def random_spanning(n_followers: int, rng: np.random.Generator, extra_edges: int, name: str = "random") -> Graph:
    """A random undirected follower graph containing a random spanning tree rooted at the leader.

    Each follower (in a random order) attaches to a random earlier node (the leader included),
    which guarantees Assumption 6; then ``extra_edges`` random follower-follower edges are added.
    """
    order = [int(i) for i in rng.permutation(np.arange(1, n_followers + 1))]
    placed = [0]
    edges: list[tuple[int, int, float]] = []
    for i in order:
        j = placed[int(rng.integers(len(placed)))]
        edges.append((i, j, 1.0))
        placed.append(i)
    for _ in range(extra_edges if n_followers >= 2 else 0):
        i, j = (int(v) for v in rng.choice(np.arange(1, n_followers + 1), size=2, replace=False))
        edges.append((i, j, 1.0))
    return from_edges(name, n_followers, edges, undirected=True)


GENERATED_TOPOLOGIES = ("line", "ring", "star", "random")


def generated_set(kind: str, n_followers: int, seed: int) -> list[Graph]:
    """A switching set of graphs of one family, each satisfying Assumption 6.

    - ``line``: the chain, then the chain with the leader also pinning the last follower;
    - ``ring``: the ring pinned at follower 1, then at follower ceil(M/2)+1 (two pins in turn);
    - ``star``: stars whose hub cycles through (up to) three followers;
    - ``random``: four random graphs with spanning trees, drawn from ``seed``.
    """
    m = n_followers
    if m < 1:
        raise GraphError(f"a topology needs at least one follower, got {m}")
    if kind == "line":
        second = line(m, "line-b")
        a = second.adjacency.copy()
        a[m, 0] = 1.0
        return [line(m, "line-a"), Graph("line-b", a)]
    if kind == "ring":
        far = m // 2 + 1 if m > 1 else 1
        return [ring(m, (1,), "ring-a"), ring(m, (far,), "ring-b")]
    if kind == "star":
        hubs = sorted({1, m // 2 + 1, m})
        return [star(m, h, f"star-{h}") for h in hubs]
    if kind == "random":
        rng = np.random.default_rng(seed)
        return [random_spanning(m, rng, extra_edges=max(1, m // 2), name=f"random-{k + 1}") for k in range(4)]
    raise GraphError(f"unknown topology {kind!r}; known: paper, {', '.join(GENERATED_TOPOLOGIES)}")
