"""The columnar building blocks of the Rerun logging (:mod:`orchestrator.view.rerun_log`,
:mod:`orchestrator.view.rerun_radio`, the live view): the two timelines and scalar series."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun as rr

from orchestrator.view import rerun_layout as L


def time_columns(steps: np.ndarray, h: float) -> list[rr.TimeColumn]:
    """``sim`` (duration, exact nanoseconds of ``k h``) and ``step`` columns for ``steps``."""
    steps = np.asarray(steps, dtype=np.int64)
    ns = np.round(steps * (h * 1e9)).astype(np.int64)
    return [rr.TimeColumn(L.SIM, duration=ns.astype("timedelta64[ns]")), rr.TimeColumn(L.STEP, sequence=steps)]


def log_scalars(rec: rr.RecordingStream, path: str, steps: np.ndarray, h: float, values: np.ndarray) -> int:
    """One scalar series; non-finite samples are left out. Returns the number of samples sent."""
    values = np.asarray(values, dtype=np.float64)
    keep = np.isfinite(values)
    if not keep.any():
        return 0
    steps, values = np.asarray(steps)[keep], values[keep]
    rr.send_columns(path, indexes=time_columns(steps, h), columns=rr.Scalars.columns(scalars=values), recording=rec)
    return int(values.size)


def piecewise(rec: rr.RecordingStream, path: str, h: float, points: Sequence[tuple[int, float]], end: int) -> None:
    """A piecewise-constant signal: its change points, then its last value again at ``end``."""
    if not points:
        return
    steps = [k for k, _ in points] + ([end] if end > points[-1][0] else [])
    values = [v for _, v in points] + ([points[-1][1]] if end > points[-1][0] else [])
    log_scalars(rec, path, np.array(steps), h, np.array(values))
