"""Convergence metrics of a run: pure functions of sampled signals, and a per-run summary.

Signals are sampled at times ``t`` (1-D, increasing). A multi-column signal is reduced to its
largest absolute component at each sample (the infinity norm), so "within the band" means every
component is. NaN samples are *missing*: they are ignored by the magnitude metrics and count as
out of the band for the enter-and-stay times. A metric with no finite sample to work on is
``None``.

Definitions
-----------

``settle_time(t, e, band)``
    Enter-and-stay time: the first sample time ``t_k`` such that ``|e(t_j)| <= band`` for every
    ``j >= k`` up to the end of the run; ``None`` if the last sample is out of the band.
``steady_max(t, e, window)``
    ``max |e|`` over the samples with ``t_a <= t <= t_b``.
``rms(t, e, window)``
    Root mean square of ``|e|`` over the same samples (the size of the steady oscillation).
``iae(t, e)``
    Integral of ``|e| dt`` over the **whole** run (trapezoidal rule), which weighs the transient.
``reach_time(t, S, band)``
    ``settle_time`` of the sliding variable: when ``|S|`` enters the band and stays.
``chattering(u, t, window)``
    Mean ``|u_{k+1} - u_k|`` per step, per input component, over the pairs of samples that both
    lie in the window (input units per step).
``consensus_reached(t, ex, ey, band, hold)``
    True iff the position errors enter the band and stay there to the end, for at least ``hold``
    seconds (``settle_time <= t_end - hold``; ``hold`` is clipped to the run's duration). In a
    summary this is ``position_consensus``; the summary's ``consensus_reached`` and ``verdict`` ask
    for the speed and heading too and name a robot driving backwards (:mod:`swarm.analysis.verdict`).

Defaults used by :func:`summarize` (and by the reproduction's acceptance criteria):
position band 0.05, velocity band 0.3 m/s, yaw band 0.35 rad, sliding band 0.1 (:data:`DEFAULT_BANDS`),
steady window ``(3.0, 10.0)`` s and ``hold`` 1.0 s. The window is clipped to the run; if the run
ends before it starts, the second half of the run is used. The effective values are written into
the summary, and a run that ends before the window's start plus ``hold`` is marked short
(``steady_window.short``, a note under the table, verdicts ``too short``: :class:`swarm.analysis.verdict.RunLength`).
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from swarm.analysis import verdict
from swarm.analysis.trajectory import Trajectory

PAPER_BAND = 0.02  # the +-0.02 steady-state bound of the paper's Fig. 3 (m)
DEFAULT_BANDS: dict[str, float] = {"position": 0.05, "velocity": 0.3, "yaw": 0.35, "sliding": 0.1}
DEFAULT_WINDOW: tuple[float, float] = (3.0, 10.0)
DEFAULT_HOLD = 1.0
ERROR_NAMES = ("ex", "ey", "ev", "ephi")
_BAND_OF = {"ex": "position", "ey": "position", "ev": "velocity", "ephi": "yaw", "S": "sliding"}
_STATS = ("settle_time", "steady_max", "rms", "iae")


# ---------------------------------------------------------------------- signal metrics


def magnitude(e: np.ndarray) -> np.ndarray:
    """``|e|`` per sample; for a ``(K, n)`` signal the largest absolute component (NaN if any is)."""
    a = np.abs(np.asarray(e, dtype=float))
    if a.ndim == 1:
        return a
    if a.shape[1] == 0:
        return np.full(a.shape[0], np.nan)
    out = a.max(axis=1)
    out[np.isnan(a).any(axis=1)] = np.nan
    return out


def _window_mask(t: np.ndarray, window: tuple[float, float]) -> np.ndarray:
    return (t >= window[0]) & (t <= window[1])


def _finite(a: np.ndarray) -> np.ndarray:
    return a[np.isfinite(a)]


def settle_time(t: np.ndarray, e: np.ndarray, band: float) -> float | None:
    """First time after which ``|e| <= band`` for the rest of the run; ``None`` if never."""
    mag = magnitude(e)
    inside = mag <= band  # NaN compares False: a missing sample is out of the band
    if mag.size == 0 or not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    k = 0 if outside.size == 0 else int(outside[-1]) + 1
    return float(t[k])


def steady_max(t: np.ndarray, e: np.ndarray, window: tuple[float, float]) -> float | None:
    """``max |e|`` over ``t_a <= t <= t_b``; ``None`` without a finite sample there."""
    vals = _finite(magnitude(e)[_window_mask(np.asarray(t), window)])
    return float(vals.max()) if vals.size else None


def rms(t: np.ndarray, e: np.ndarray, window: tuple[float, float]) -> float | None:
    """Root mean square of ``|e|`` over ``t_a <= t <= t_b``; ``None`` without a finite sample."""
    vals = _finite(magnitude(e)[_window_mask(np.asarray(t), window)])
    return float(np.sqrt(np.mean(vals**2))) if vals.size else None


def iae(t: np.ndarray, e: np.ndarray) -> float | None:
    """Integral of ``|e| dt`` over the run (trapezoidal; intervals with a NaN end are skipped)."""
    mag, t = magnitude(e), np.asarray(t, dtype=float)
    if mag.size < 2:
        return None
    areas = 0.5 * (mag[1:] + mag[:-1]) * np.diff(t)
    areas = _finite(areas)
    return float(areas.sum()) if areas.size else None


def reach_time(t: np.ndarray, s: np.ndarray, band: float) -> float | None:
    """When the sliding variable enters ``|S| <= band`` and stays; ``None`` if never."""
    return settle_time(t, s, band)


def chattering(u: np.ndarray, t: np.ndarray, window: tuple[float, float]) -> list[float | None]:
    """Mean ``|u_{k+1} - u_k|`` per step and input component, over sample pairs in the window."""
    u = np.asarray(u, dtype=float)
    if u.ndim == 1:
        u = u[:, None]
    mask = _window_mask(np.asarray(t), window)
    pairs = mask[1:] & mask[:-1]
    du = np.abs(np.diff(u, axis=0))[pairs]
    out: list[float | None] = []
    for j in range(u.shape[1]):
        vals = _finite(du[:, j])
        out.append(float(vals.mean()) if vals.size else None)
    return out


def consensus_reached(t: np.ndarray, ex: np.ndarray, ey: np.ndarray, band: float, hold: float = DEFAULT_HOLD) -> bool:
    """Position errors enter the band and stay there to the end, for at least ``hold`` seconds."""
    t = np.asarray(t, dtype=float)
    ts = settle_time(t, np.column_stack([ex, ey]), band)
    if ts is None:
        return False
    hold = min(hold, float(t[-1] - t[0]))
    return ts <= float(t[-1]) - hold + 1e-12


def effective_window(t: np.ndarray, window: tuple[float, float]) -> tuple[float, float]:
    """``window`` clipped to ``[t_0, t_end]``; the second half of the run if that leaves nothing."""
    if len(t) == 0:
        return (0.0, 0.0)
    t0, t1 = float(t[0]), float(t[-1])
    a, b = max(float(window[0]), t0), min(float(window[1]), t1)
    if a >= b:
        a, b = t0 + 0.5 * (t1 - t0), t1
    return (a, b)


# ---------------------------------------------------------------------- summary


def signal_stats(t: np.ndarray, e: np.ndarray, band: float, window: tuple[float, float]) -> dict[str, float | None]:
    """``settle_time``, ``steady_max``, ``rms`` (window) and ``iae`` (whole run) of one signal."""
    return {
        "settle_time": settle_time(t, e, band),
        "steady_max": steady_max(t, e, window),
        "rms": rms(t, e, window),
        "iae": iae(t, e),
    }


def follower_summary(traj: Trajectory, i: int, bands: Mapping[str, float], length: verdict.RunLength) -> dict[str, Any]:
    """Metrics and verdict of follower ``i`` (see :func:`summarize` for the layout)."""
    t, err, window, hold = traj.t, traj.errors(i), length.used, length.hold
    out: dict[str, Any] = {}
    for j, name in enumerate(ERROR_NAMES):
        out[name] = signal_stats(t, err[:, j], bands[_BAND_OF[name]], window)
    out["position"] = signal_stats(t, err[:, :2], bands["position"], window)
    out["S"] = signal_stats(t, traj.s[i], bands["sliding"], window)
    out["S"]["reach_time"] = reach_time(t, traj.s[i], bands["sliding"])
    out["chattering"] = chattering(traj.u[i], t, window)
    out["position_consensus"] = consensus_reached(t, err[:, 0], err[:, 1], bands["position"], hold)
    x = traj.x[i]
    out["out_at_end"] = bool(np.isfinite(x).all(axis=1).any() and not np.isfinite(x[-1]).all())  # a fault took it out
    backwards = backwards_fraction(traj, i, window)
    out["backwards_fraction"] = backwards
    out["reversed"] = verdict.is_reversed(backwards)
    settle = {
        "position": out["position"]["settle_time"],
        "ev": out["ev"]["settle_time"],
        "ephi": out["ephi"]["settle_time"],
    }
    defined = {
        "position": verdict.finite_any(err[:, :2]),
        "ev": verdict.finite_any(err[:, 2]),
        "ephi": verdict.finite_any(err[:, 3]),
    }
    t_end = float(t[-1]) if t.size else 0.0
    out["verdict"] = verdict.follower_verdict(settle, defined, t_end, length, out["reversed"], out["out_at_end"])
    out["consensus_reached"] = out["verdict"] == verdict.YES
    return out


def backwards_fraction(traj: Trajectory, i: int, window: tuple[float, float]) -> float | None:
    """The share of ``window``'s samples in which follower ``i`` drives against the leader's direction
    (:func:`swarm.analysis.verdict.backwards_fraction`); ``None`` unless it is a WMR: only a WMR's speed and
    heading are states that can disagree with its consensus coordinates (eq. 31), an integrator's
    are derived from them."""
    if traj.plant_models[i] != "wmr":
        return None
    return verdict.backwards_fraction(traj.pose(i)[:, 2], traj.pose(0)[:, 2], _window_mask(traj.t, window))


def reversed_followers(traj: Trajectory, window: tuple[float, float] = DEFAULT_WINDOW) -> tuple[int, ...]:
    """The followers that drive backwards over the (effective) steady window, as :func:`summarize` says."""
    win = effective_window(traj.t, window)
    return tuple(i for i in traj.followers if verdict.is_reversed(backwards_fraction(traj, i, win)))


def _worst(values: Sequence[float | None], none_wins: bool) -> float | None:
    """Max over followers; ``None`` if any is ``None`` and ``none_wins``, or if all are."""
    if none_wins and any(v is None for v in values):
        return None
    finite = [v for v in values if v is not None]
    return max(finite) if finite else None


def swarm_summary(per_follower: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """Swarm aggregate: the worst follower for each metric (a never-settled follower makes it ``None``),
    over the followers still in the swarm at the end (every follower if none is)."""
    rows = [r for r in per_follower.values() if not r.get("out_at_end")] or list(per_follower.values())
    out: dict[str, Any] = {}
    for name in (*ERROR_NAMES, "position", "S"):
        keys = _STATS + (("reach_time",) if name == "S" else ())
        out[name] = {
            key: _worst([r[name][key] for r in rows], none_wins=key in ("settle_time", "reach_time")) for key in keys
        }
    width = max((len(r["chattering"]) for r in rows), default=0)
    out["chattering"] = [
        _worst([r["chattering"][j] for r in rows if j < len(r["chattering"])], False) for j in range(width)
    ]
    out["position_consensus"] = bool(rows) and all(r["position_consensus"] for r in rows)
    out["verdict"] = verdict.swarm_verdict([r["verdict"] for r in per_follower.values()])
    out["consensus_reached"] = out["verdict"] == verdict.YES
    out["reversed"] = [i for i, r in per_follower.items() if r["reversed"] and not r.get("out_at_end")]
    return out


def summarize(
    traj: Trajectory,
    bands: Mapping[str, float] | None = None,
    window: tuple[float, float] = DEFAULT_WINDOW,
    hold: float = DEFAULT_HOLD,
) -> dict[str, Any]:
    """Per-follower and swarm-level metrics of a run, JSON-serialisable (``None`` for NaN).

    ``bands`` overrides entries of :data:`DEFAULT_BANDS`. Layout::

        {"bands": {...}, "window": [t_a, t_b], "hold": s, "h": s, "duration": s, "n_steps": K,
         "steady_window": {"nominal", "used", "clipped", "short", "min_duration", "note"},
         "notes": [sentences for the reader: a short run, robots driving backwards],
         "followers": {"1": {"ex"|"ey"|"ev"|"ephi"|"position"|"S":
                                 {"settle_time", "steady_max", "rms", "iae"} (+ "reach_time" for S),
                             "chattering": [per input],
                             "verdict": "yes" | "no" | "reversed" | "too short" | "out",
                             "consensus_reached": verdict == "yes" (position, speed and heading),
                             "position_consensus": bool (positions only),
                             "reversed": bool, "backwards_fraction": share of the steady window
                                 driving against the leader (None for a non-WMR),
                             "out_at_end": bool (no state at the last step: a fault took it out)}, ...},
         "swarm": same keys, worst follower of those not out at the end
                  ("reversed": the ids of the reversed followers)}

    ``position`` is ``max(|ex|, |ey|)`` and ``S`` the largest ``|S_i|`` component. The verdicts are
    those of :mod:`swarm.analysis.verdict`.
    """
    b = {**DEFAULT_BANDS, **(dict(bands) if bands else {})}
    win = effective_window(traj.t, window)
    length = verdict.RunLength(traj.duration, traj.h, (float(window[0]), float(window[1])), win, hold)
    followers = {str(i): follower_summary(traj, i, b, length) for i in traj.followers}
    swarm = swarm_summary(followers)
    summary = {
        "bands": b,
        "window": list(win),
        "hold": hold,
        "h": traj.h,
        "duration": traj.duration,
        "n_steps": traj.n_steps,
        "steady_window": length.as_json(),
        "notes": notes(length, swarm["reversed"]),
        "followers": followers,
        "swarm": swarm,
    }
    return to_jsonable(summary)


def notes(length: verdict.RunLength, reversed_ids: Sequence[str]) -> list[str]:
    """What a reader of the table must know besides the numbers: a short run, robots driving backwards."""
    out = [n for n in [length.note()] if n]
    if reversed_ids:
        many = len(reversed_ids) > 1
        out.append(
            f"reversed: follower{'s' if many else ''} {', '.join(reversed_ids)} drive{'' if many else 's'} "
            "backwards (speed against the leader's, heading error ~pi): in place in the consensus coordinates "
            "of eq. (31), which cannot tell (v, phi) from (-v, phi + pi), but not in speed and heading"
        )
    return out


def to_jsonable(obj: Any) -> Any:
    """Plain JSON types: numpy scalars/arrays to Python, NaN and infinities to ``None``."""
    if isinstance(obj, Mapping):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else None
    return obj


# ---------------------------------------------------------------------- table


def _fmt(value: Any, digits: int = 3) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "NO"
    if isinstance(value, list):
        return "/".join(_fmt(v, digits) for v in value)
    return f"{value:.{digits}g}" if abs(value) < 1e-3 and value != 0 else f"{value:.{digits}f}"


TABLE_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("t_pos (s)", "position", "settle_time"),
    ("|ex|max", "ex", "steady_max"),
    ("|ey|max", "ey", "steady_max"),
    ("t_v (s)", "ev", "settle_time"),
    ("|ev|max", "ev", "steady_max"),
    ("t_phi (s)", "ephi", "settle_time"),
    ("|ephi|max", "ephi", "steady_max"),
    ("t_S (s)", "S", "reach_time"),
    ("|S|max", "S", "steady_max"),
    ("IAE pos", "position", "iae"),
)


def table_rows(summary: Mapping[str, Any]) -> list[list[str]]:
    """The cells of :func:`format_table`: one row per follower, then the swarm row."""
    rows = []
    entries = [(f"{i} (out)" if f.get("out_at_end") else f"{i}", f) for i, f in summary["followers"].items()]
    entries.append(("swarm", summary["swarm"]))
    for label, entry in entries:
        cells = [label] + [_fmt(entry[sig][key]) for _, sig, key in TABLE_COLUMNS]
        cells += [_fmt(entry["chattering"], 3), verdict.describe(entry["verdict"])]
        rows.append(cells)
    return rows


def format_table(summary: Mapping[str, Any], width: int = 150) -> str:
    """Plain-text table of a summary (no colour codes, so it reads the same in a CI log)."""
    from rich import box
    from rich.console import Console
    from rich.table import Table

    b, w = summary["bands"], summary["window"]
    title = (
        f"bands: pos {b['position']}, v {b['velocity']}, yaw {b['yaw']} rad, S {b['sliding']}"
        f" | steady window [{w[0]:g}, {w[1]:g}] s"
    )
    if summary.get("steady_window", {}).get("short"):
        title += " (SHORT RUN: see the note below)"
    table = Table(title=title, box=box.ASCII2, show_lines=False)
    table.add_column("agent")
    for name, _, _ in TABLE_COLUMNS:
        table.add_column(name, justify="right")
    table.add_column("chatter |du|", justify="right")
    table.add_column("consensus", justify="center")
    for row in table_rows(summary):
        table.add_row(*row)
    buf = io.StringIO()
    console = Console(file=buf, width=width, force_terminal=False, color_system=None, highlight=False)
    console.print(table)
    for note in summary.get("notes", ()):
        console.print(f"note: {note}", soft_wrap=False, overflow="fold")
    return buf.getvalue()
