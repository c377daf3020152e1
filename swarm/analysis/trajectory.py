"""The in-memory result of a run, and its CSV form.

A :class:`Trajectory` holds, for every step ``k = 0..K-1`` (time ``t_k = k*h``) and every agent
(0 is the leader, ``1..M`` the followers): the plant outputs ``x``, the consensus coordinates
``z``, the inputs ``u`` applied over ``[t_k, t_k+1)``, the sliding variable ``S``, the auxiliary
input ``v``, the switching gain in use and the graph index ``sigma`` in force. Arrays are
allocated NaN-filled (``sigma`` with ``-1``) and filled in by whoever runs the swarm.

Derived quantities, as in the paper's section 6:

- :meth:`Trajectory.pose` -> ``px, py, v, phi``. A WMR's outputs are exactly that. For an
  ``integrator`` plant (whose outputs are ``z``), ``px, py = z1, z2``, speed ``v = |(z3, z4)|``
  and heading ``phi = atan2(z4, z3)``; with only two outputs (single integrator) ``v`` and
  ``phi`` are NaN.
- :meth:`Trajectory.errors` -> ``ex = px_i - px_0 - p_i,x``, ``ey = py_i - py_0 - p_i,y``,
  ``ev = v_i - v_0`` (speeds) and ``ephi = wrap(phi_i - phi_0)`` in ``(-pi, pi]``.
- :meth:`Trajectory.z_errors` -> ``z_i - z_0 - p_i``.

CSV format (:meth:`Trajectory.to_csv`, format version 1)
--------------------------------------------------------

Long format, one row per agent per step, **step-major**: all agents of step 0 (agent 0 first,
then 1..M in ascending order), then step 1, and so on. Comma-separated, ``\\n`` line ends, one
header line and no comment lines. Columns::

    k,t,agent,sigma,px,py,v,phi,ex,ey,ev,ephi,z1,z2,z3,z4,u1,u2,s1,s2,v1,v2,gain1,gain2[,x1..xN]

- ``k``, ``agent``, ``sigma`` are integers (``sigma`` is ``-1`` where unset); every other field is
  a float written with 17 significant digits (``%.17g``), so reading it back gives the very same
  binary64 value. NaN (not defined / not recorded) is written as an **empty field**.
- ``px..phi`` are :meth:`~Trajectory.pose`, ``ex..ephi`` are :meth:`~Trajectory.errors` (for the
  leader they are its errors against itself: 0, or empty where undefined), ``z*`` is ``z``, and
  ``u*``, ``s*``, ``v*``, ``gain*`` are ``u``, ``S``, ``v`` and the switching gain (empty for the
  leader's ``S``, ``v`` and gain).
- There are ``max(4, nz)`` ``z`` columns and ``max(2, m)`` columns of each of ``u, s, v, gain``;
  missing components (e.g. ``z3, z4`` of a single-integrator swarm) are empty.
- Raw plant outputs ``x1..xN`` are appended **only if some agent is not a WMR** (a WMR's outputs
  *are* ``px, py, v, phi``, so they are not repeated). ``N`` is the largest output count of the
  non-WMR agents; a WMR agent's ``x*`` fields are empty.

What the CSV cannot hold (``h``, the plant model and formation offset of each agent, the sizes
``nx``, ``nz``, ``m``) is in a JSON sidecar written next to it, ``<name>.meta.json``
(:meth:`Trajectory.meta`); the run's ``metrics.json`` carries the same object under the key
``"trajectory"``. :meth:`Trajectory.from_csv` reads either and reconstructs the trajectory
bit for bit.
"""

from __future__ import annotations

import io
import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from swarm import files

FORMAT_VERSION = 1
PLANT_MODELS = ("wmr", "integrator")
BASE_COLUMNS = ("k", "t", "agent", "sigma", "px", "py", "v", "phi", "ex", "ey", "ev", "ephi")
_INT_COLUMNS = frozenset({"k", "agent", "sigma"})
_EMPTY_FIELD = re.compile(r"(?<=,)(?=,|$)", re.MULTILINE)


class TrajectoryError(ValueError):
    """A trajectory (or trajectory file) that is inconsistent; the message names the culprit."""


def wrap_angle(a: np.ndarray | float) -> np.ndarray:
    """Wrap angles to ``(-pi, pi]`` (NaN stays NaN)."""
    return math.pi - np.mod(math.pi - np.asarray(a, dtype=float), 2.0 * math.pi)


def unwrap_angle(a: np.ndarray) -> np.ndarray:
    """A wrapped angle signal made continuous (jumps of more than pi taken as a wrap), NaN kept:
    the finite samples are unwrapped as one sequence, so a gap does not restart the branch."""
    arr = np.asarray(a, dtype=float)
    out = arr.copy()
    ok = np.isfinite(arr)
    out[ok] = np.unwrap(arr[ok])
    return out


def meta_path_for(csv_path: str | Path) -> Path:
    """The sidecar path of a trajectory CSV: ``run/trajectories.csv`` -> ``run/trajectories.meta.json``."""
    p = Path(csv_path)
    return p.with_name(p.stem + ".meta.json")


@dataclass(eq=False)
class Trajectory:
    """Per-step record of a run; see the module docstring for conventions and the CSV format."""

    h: float
    t: np.ndarray  # (K,) times k*h, k = 0..K-1
    sigma: np.ndarray  # (K,) int, graph index in force at step k
    agents: tuple[int, ...]  # (0, 1, ..., M)
    plant_models: dict[int, str]  # "wmr" | "integrator"
    offsets: dict[int, np.ndarray]  # (nz,) formation offset p_i (zeros for the leader)
    x: dict[int, np.ndarray]  # (K, nx_i) plant outputs at step k
    z: dict[int, np.ndarray]  # (K, nz) consensus coordinates at step k
    u: dict[int, np.ndarray]  # (K, m) inputs applied over [t_k, t_k+1) (leader: its own inputs)
    s: dict[int, np.ndarray]  # (K, m) sliding variable S_i (NaN for the leader)
    v: dict[int, np.ndarray]  # (K, m) auxiliary input v_i (NaN for the leader)
    gain: dict[int, np.ndarray]  # (K, m) switching gain k_i in use (NaN where none)

    # ------------------------------------------------------------------ construction

    @classmethod
    def allocate(
        cls,
        h: float,
        n_steps: int,
        agents: Sequence[int],
        plant_models: Mapping[int, str],
        offsets: Mapping[int, Sequence[float] | np.ndarray],
        nx: Mapping[int, int],
        nz: int,
        m: int,
    ) -> Trajectory:
        """NaN-filled arrays for ``n_steps`` steps (``t = k*h``, ``sigma = -1``).

        ``offsets`` may omit the leader (zeros are used); every array is owned by the result.
        """
        agents = tuple(int(i) for i in agents)
        if not (h > 0 and math.isfinite(h)):
            raise TrajectoryError(f"h must be a positive finite step (got {h!r})")
        if n_steps < 0:
            raise TrajectoryError(f"n_steps must be >= 0 (got {n_steps})")
        if agents != tuple(range(len(agents))) or not agents:
            raise TrajectoryError(f"agents must be 0, 1, ..., M (got {agents})")

        def nan(*shape: int) -> np.ndarray:
            return np.full(shape, np.nan)

        offs = {i: _offset(i, offsets.get(i), nz) for i in agents}
        traj = cls(
            h=float(h),
            t=np.arange(n_steps) * float(h),
            sigma=np.full(n_steps, -1, dtype=np.int64),
            agents=agents,
            plant_models={i: str(plant_models[i]) for i in agents},
            offsets=offs,
            x={i: nan(n_steps, int(nx[i])) for i in agents},
            z={i: nan(n_steps, nz) for i in agents},
            u={i: nan(n_steps, m) for i in agents},
            s={i: nan(n_steps, m) for i in agents},
            v={i: nan(n_steps, m) for i in agents},
            gain={i: nan(n_steps, m) for i in agents},
        )
        traj.validate()
        return traj

    def validate(self) -> None:
        """Check shapes and plant models; raise :class:`TrajectoryError` naming the culprit."""
        n = self.n_steps
        if self.sigma.shape != (n,):
            raise TrajectoryError(f"sigma has shape {self.sigma.shape}, expected ({n},)")
        for i in self.agents:
            model = self.plant_models.get(i)
            if model not in PLANT_MODELS:
                raise TrajectoryError(f"agent {i}: plant model must be one of {PLANT_MODELS} (got {model!r})")
            if model == "wmr" and self.x[i].shape[1] != 4:
                raise TrajectoryError(f"agent {i}: a WMR has 4 outputs (got {self.x[i].shape[1]})")
            if self.offsets[i].shape != (self.nz,):
                raise TrajectoryError(f"agent {i}: offset has shape {self.offsets[i].shape}, expected ({self.nz},)")
            for name, arr, width in self._arrays(i):
                if arr.ndim != 2 or arr.shape[0] != n or (width is not None and arr.shape[1] != width):
                    want = f"({n}, {width if width is not None else 'n'})"
                    raise TrajectoryError(f"agent {i}: {name} has shape {arr.shape}, expected {want}")

    def _arrays(self, i: int) -> list[tuple[str, np.ndarray, int | None]]:
        return [
            ("x", self.x[i], None),
            ("z", self.z[i], self.nz),
            ("u", self.u[i], self.m),
            ("s", self.s[i], self.m),
            ("v", self.v[i], self.m),
            ("gain", self.gain[i], self.m),
        ]

    def record(
        self,
        k: int,
        i: int,
        *,
        x: Sequence[float] | np.ndarray,
        z: Sequence[float] | np.ndarray,
        u: Sequence[float] | np.ndarray,
        s: Sequence[float] | np.ndarray | None = None,
        v: Sequence[float] | np.ndarray | None = None,
        gain: Sequence[float] | np.ndarray | float | None = None,
    ) -> None:
        """Store agent ``i``'s values for step ``k`` (``None`` leaves NaN)."""
        self.x[i][k] = x
        self.z[i][k] = z
        self.u[i][k] = u
        if s is not None:
            self.s[i][k] = s
        if v is not None:
            self.v[i][k] = v
        if gain is not None:
            self.gain[i][k] = gain

    def truncated(self, n_steps: int) -> Trajectory:
        """A copy holding only the first ``n_steps`` steps (e.g. a run stopped early)."""
        n = max(0, min(int(n_steps), self.n_steps))

        def cut(d: dict[int, np.ndarray]) -> dict[int, np.ndarray]:
            return {i: a[:n].copy() for i, a in d.items()}

        return Trajectory(
            h=self.h,
            t=self.t[:n].copy(),
            sigma=self.sigma[:n].copy(),
            agents=self.agents,
            plant_models=dict(self.plant_models),
            offsets={i: o.copy() for i, o in self.offsets.items()},
            x=cut(self.x),
            z=cut(self.z),
            u=cut(self.u),
            s=cut(self.s),
            v=cut(self.v),
            gain=cut(self.gain),
        )

    # ------------------------------------------------------------------ shape

    @property
    def n_steps(self) -> int:
        """Number of recorded steps ``K``."""
        return int(self.t.shape[0])

    @property
    def followers(self) -> tuple[int, ...]:
        """Agents ``1..M``."""
        return tuple(i for i in self.agents if i != 0)

    @property
    def nz(self) -> int:
        """Size of the consensus coordinates."""
        return int(self.z[self.agents[0]].shape[1])

    @property
    def m(self) -> int:
        """Size of the input."""
        return int(self.u[self.agents[0]].shape[1])

    @property
    def nx(self) -> dict[int, int]:
        """Number of plant outputs per agent."""
        return {i: int(self.x[i].shape[1]) for i in self.agents}

    @property
    def duration(self) -> float:
        """Time of the last step (0 for an empty trajectory)."""
        return float(self.t[-1]) if self.n_steps else 0.0

    # ------------------------------------------------------------------ derived quantities

    def pose(self, i: int) -> np.ndarray:
        """``(K, 4)``: ``px, py, v, phi`` of agent ``i`` (NaN where undefined)."""
        if self.plant_models[i] == "wmr":
            return self.x[i][:, :4].copy()
        z = self.z[i]
        out = np.full((self.n_steps, 4), np.nan)
        out[:, : min(2, z.shape[1])] = z[:, :2]
        if z.shape[1] >= 4:
            out[:, 2] = np.hypot(z[:, 2], z[:, 3])
            out[:, 3] = np.arctan2(z[:, 3], z[:, 2])
        return out

    def errors(self, i: int) -> np.ndarray:
        """``(K, 4)``: ``ex, ey, ev, ephi`` of agent ``i`` against the leader (agent 0)."""
        pi, p0 = self.pose(i), self.pose(0)
        off = self.offsets[i]
        e = pi - p0
        e[:, 0] -= off[0] if off.shape[0] > 0 else 0.0
        e[:, 1] -= off[1] if off.shape[0] > 1 else 0.0
        e[:, 3] = wrap_angle(e[:, 3])
        return e

    def z_errors(self, i: int) -> np.ndarray:
        """``(K, nz)``: ``z_i - z_0 - p_i``."""
        return self.z[i] - self.z[0] - self.offsets[i]

    def equals(self, other: Trajectory) -> bool:
        """Bitwise equality of every field (NaN equals NaN)."""
        if not isinstance(other, Trajectory):
            return False
        same = (
            self.h == other.h
            and self.agents == other.agents
            and self.plant_models == other.plant_models
            and _same(self.t, other.t)
            and _same(self.sigma, other.sigma)
        )
        if not same:
            return False
        fields = ("offsets", "x", "z", "u", "s", "v", "gain")
        return all(_same(getattr(self, f)[i], getattr(other, f)[i]) for f in fields for i in self.agents)

    # ------------------------------------------------------------------ CSV

    def meta(self) -> dict[str, Any]:
        """JSON-serialisable description of what the CSV does not hold."""
        return {
            "format": "swarm-trajectory",
            "version": FORMAT_VERSION,
            "h": self.h,
            "n_steps": self.n_steps,
            "agents": list(self.agents),
            "plant_models": {str(i): self.plant_models[i] for i in self.agents},
            "offsets": {str(i): [float(c) for c in self.offsets[i]] for i in self.agents},
            "nx": {str(i): n for i, n in self.nx.items()},
            "nz": self.nz,
            "m": self.m,
        }

    def csv_columns(self) -> list[str]:
        """The header of :meth:`to_csv` for this trajectory."""
        nzc, mc = max(4, self.nz), max(2, self.m)
        cols = list(BASE_COLUMNS)
        cols += [f"z{j + 1}" for j in range(nzc)]
        for name in ("u", "s", "v", "gain"):
            cols += [f"{name}{j + 1}" for j in range(mc)]
        cols += [f"x{j + 1}" for j in range(self._raw_x_width())]
        return cols

    def _raw_x_width(self) -> int:
        widths = [self.x[i].shape[1] for i in self.agents if self.plant_models[i] != "wmr"]
        return max(widths, default=0)

    def to_table(self) -> np.ndarray:
        """``(K*(M+1), ncols)`` float table in CSV row order and :meth:`csv_columns` order."""
        cols = self.csv_columns()
        n_agents, n = len(self.agents), self.n_steps
        table = np.full((n, n_agents, len(cols)), np.nan)
        col = {c: j for j, c in enumerate(cols)}
        for a, i in enumerate(self.agents):
            block = table[:, a, :]
            block[:, col["k"]] = np.arange(n)
            block[:, col["t"]] = self.t
            block[:, col["agent"]] = i
            block[:, col["sigma"]] = self.sigma
            block[:, col["px"] : col["phi"] + 1] = self.pose(i)
            block[:, col["ex"] : col["ephi"] + 1] = self.errors(i)
            for name, arr in (("z", self.z[i]), ("u", self.u[i]), ("s", self.s[i]), ("v", self.v[i])):
                block[:, col[f"{name}1"] : col[f"{name}1"] + arr.shape[1]] = arr
            block[:, col["gain1"] : col["gain1"] + self.m] = self.gain[i]
            if self.plant_models[i] != "wmr":
                block[:, col["x1"] : col["x1"] + self.x[i].shape[1]] = self.x[i]
        return table.reshape(n * n_agents, len(cols))

    def to_csv(self, path: str | Path, *, write_meta: bool = True) -> Path:
        """Write the CSV (and, unless ``write_meta=False``, its ``.meta.json`` sidecar); return the path."""
        path = Path(path)
        cols = self.csv_columns()
        files.write_atomic(path, ",".join(cols) + "\n" + _csv_body(self.to_table(), cols))
        if write_meta:
            files.write_atomic(meta_path_for(path), json.dumps(self.meta(), indent=2) + "\n")
        return path

    @classmethod
    def from_csv(cls, path: str | Path, meta: Mapping[str, Any] | str | Path | None = None) -> Trajectory:
        """Read a CSV written by :meth:`to_csv`.

        ``meta`` is the :meth:`meta` dict, or a path to the sidecar or to a ``metrics.json`` holding
        it under ``"trajectory"``; by default the sidecar next to ``path`` is used.
        """
        path = Path(path)
        info = _load_meta(path, meta)
        text = path.read_text(encoding="utf-8")
        header, _, body = text.partition("\n")
        cols = header.strip().split(",")
        data = _parse_body(path, body, len(cols))
        return _from_table(path, cols, data, info)


# ---------------------------------------------------------------------- helpers


_KEY_COLUMNS = BASE_COLUMNS.index("px")
"""``k, t, agent, sigma``: the leading columns every row has, recorded or not."""


def _csv_body(table: np.ndarray, cols: list[str]) -> str:
    """The CSV rows of :meth:`Trajectory.to_table` (``%d`` / ``%.17g``, NaN as an empty field).

    Rows with nothing recorded past the key columns (the steps after a faulted run stopped, often
    most of the table) are written as their key fields and a run of commas, so a run killed early
    costs the formatting of what it recorded, not of its whole planned length."""
    fmt = ["%d" if c in _INT_COLUMNS else "%.17g" for c in cols]
    empty = np.isnan(table[:, _KEY_COLUMNS:]).all(axis=1)
    lines = np.empty(len(table), dtype=object)
    lines[~empty] = _formatted(table[~empty], fmt)
    lines[empty] = [row + "," * (len(cols) - _KEY_COLUMNS) for row in _formatted(table[empty, :_KEY_COLUMNS], fmt)]
    return "".join(line + "\n" for line in lines).replace(",nan", ",")


def _formatted(rows: np.ndarray, fmt: list[str]) -> list[str]:
    line = ",".join(fmt[: rows.shape[1]])  # what np.savetxt does, on Python floats (several times faster)
    return [line % row for row in map(tuple, rows.tolist())]


def _offset(i: int, value: Sequence[float] | np.ndarray | None, nz: int) -> np.ndarray:
    if value is None:
        return np.zeros(nz)
    arr = np.array(value, dtype=float).reshape(-1)
    if arr.shape[0] < nz:  # e.g. [px, py] only: pad the velocity components with zeros
        arr = np.concatenate([arr, np.zeros(nz - arr.shape[0])])
    if arr.shape[0] != nz:
        raise TrajectoryError(f"agent {i}: offset has {arr.shape[0]} components, expected {nz}")
    return arr


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype.kind == b.dtype.kind and bool(np.array_equal(a, b, equal_nan=True))


def _load_meta(path: Path, meta: Mapping[str, Any] | str | Path | None) -> Mapping[str, Any]:
    if isinstance(meta, Mapping):
        info = meta
    else:
        src = Path(meta) if meta is not None else meta_path_for(path)
        if not src.exists():
            raise TrajectoryError(
                f"{path}: no metadata ({src} not found); pass meta= the sidecar or the run's metrics.json"
            )
        info = json.loads(src.read_text(encoding="utf-8"))
    info = info.get("trajectory", info)
    if info.get("format") != "swarm-trajectory" or info.get("version") != FORMAT_VERSION:
        raise TrajectoryError(f"{path}: metadata is not swarm-trajectory version {FORMAT_VERSION}")
    return info


def _parse_body(path: Path, body: str, n_cols: int) -> np.ndarray:
    if not body.strip():
        return np.empty((0, n_cols))
    filled = _EMPTY_FIELD.sub("nan", body.rstrip("\n"))
    try:
        data = np.loadtxt(io.StringIO(filled), delimiter=",", dtype=float, ndmin=2)
    except ValueError as exc:
        raise TrajectoryError(f"{path}: malformed CSV body: {exc}") from exc
    if data.shape[1] != n_cols:
        raise TrajectoryError(f"{path}: rows have {data.shape[1]} fields, the header {n_cols}")
    return data


def _from_table(path: Path, cols: list[str], data: np.ndarray, info: Mapping[str, Any]) -> Trajectory:
    agents = tuple(int(i) for i in info["agents"])
    models = {i: info["plant_models"][str(i)] for i in agents}
    nx = {i: int(info["nx"][str(i)]) for i in agents}
    nz, m = int(info["nz"]), int(info["m"])
    n_agents = len(agents)
    if data.shape[0] % n_agents:
        raise TrajectoryError(f"{path}: {data.shape[0]} rows is not a multiple of {n_agents} agents")
    n = data.shape[0] // n_agents
    col = {c: j for j, c in enumerate(cols)}
    missing = [c for c in ("k", "t", "agent", "sigma", "px", "z1", "u1", "s1", "v1", "gain1") if c not in col]
    if missing:
        raise TrajectoryError(f"{path}: missing columns {missing}")
    cube = data.reshape(n, n_agents, len(cols))
    if not np.array_equal(cube[:, :, col["agent"]], np.broadcast_to(np.array(agents), (n, n_agents))):
        raise TrajectoryError(f"{path}: rows are not step-major with agents {agents} in order")
    if not np.array_equal(cube[:, 0, col["k"]], np.arange(n)):
        raise TrajectoryError(f"{path}: column k is not 0..{n - 1}")
    offsets = {i: info["offsets"][str(i)] for i in agents}
    traj = Trajectory.allocate(float(info["h"]), n, agents, models, offsets, nx, nz, m)
    traj.t[:] = cube[:, 0, col["t"]]
    traj.sigma[:] = cube[:, 0, col["sigma"]].astype(np.int64)
    for a, i in enumerate(agents):
        block = cube[:, a, :]
        if models[i] == "wmr":
            traj.x[i][:] = block[:, col["px"] : col["px"] + 4]
        else:
            traj.x[i][:] = block[:, col["x1"] : col["x1"] + nx[i]]
        for name, width in (("z", nz), ("u", m), ("s", m), ("v", m), ("gain", m)):
            getattr(traj, name)[i][:] = block[:, col[f"{name}1"] : col[f"{name}1"] + width]
    return traj
