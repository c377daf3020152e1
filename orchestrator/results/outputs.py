"""Write the outputs of one run into a directory.

Layout of ``out_dir`` (keys of the returned dict in brackets)::

    trajectories.csv          [trajectories]     Trajectory.to_csv (format in swarm/analysis/trajectory.py)
    trajectories.meta.json    [trajectory_meta]  its sidecar: h, agents, plant models, offsets, sizes
    metrics.json              [metrics]          summary + extra + "trajectory" (the same meta)
    metrics.txt               [table]            metrics.format_table(summary)
    figures/fig*.png          [fig2_topology, fig3_position_errors, ...]  figures.write_figures

``metrics.json`` is one JSON object: the keys of the summary (``bands``, ``window``, ``hold``,
``h``, ``duration``, ``n_steps``, ``followers``, ``swarm``), then the caller's ``extra`` keys
(e.g. ``scenario``, ``seed``, ``clock``), ``versions`` (package versions, unless ``extra`` gives
them) and ``trajectory`` (:meth:`~swarm.analysis.trajectory.Trajectory.meta`, so
``Trajectory.from_csv(out_dir / "trajectories.csv", meta=out_dir / "metrics.json")`` works even
without the sidecar). It never contains NaN or infinities (they are ``null``); it is written to a
temporary file and renamed, so a reader never sees half of it.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from orchestrator.record import versions
from swarm import files
from swarm.analysis import metrics
from swarm.analysis.trajectory import Trajectory, meta_path_for

RESERVED_KEYS = frozenset({"trajectory"})


def metrics_document(traj: Trajectory, summary: Mapping[str, Any], extra: Mapping[str, Any]) -> dict[str, Any]:
    """The object written to ``metrics.json``; ``extra`` may repeat a summary key (e.g. ``h``) only
    with the same value."""
    differ = {k for k in set(extra) & set(summary) if metrics.to_jsonable(extra[k]) != summary[k]}
    clash = sorted(differ | (set(extra) & RESERVED_KEYS))
    if clash:
        raise ValueError(f"metrics.json: extra keys {clash} would overwrite the summary")
    doc: dict[str, Any] = dict(summary)
    doc.update(extra)
    doc.setdefault("versions", versions.of_metrics())
    doc["trajectory"] = traj.meta()
    return metrics.to_jsonable(doc)


def write_json(path: Path, obj: Any) -> Path:
    """Write ``obj`` as strict JSON (no NaN), atomically (temporary file + rename)."""
    return files.write_atomic(path, json.dumps(obj, indent=2, allow_nan=False, default=str) + "\n")


def write_run_outputs(
    out_dir: str | Path,
    traj: Trajectory,
    summary: Mapping[str, Any] | None = None,
    extra: Mapping[str, Any] | None = None,
    *,
    with_figures: bool = True,
    dpi: int | None = None,
    banner: str = "",
) -> dict[str, Path]:
    """Write CSV, metrics (JSON and text table) and figures of a run; return what was written.

    ``summary`` defaults to :func:`swarm.analysis.metrics.summarize` with its defaults; ``banner`` (e.g.
    "INVALID RESULT: ...") goes above the table in ``metrics.txt``; ``dpi`` defaults to the figures'
    own (:data:`orchestrator.view.figures.DPI`). Matplotlib is imported only to draw figures.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = metrics.summarize(traj) if summary is None else summary
    doc = metrics_document(traj, summary, extra or {})
    written: dict[str, Path] = {}
    written["trajectories"] = traj.to_csv(out / "trajectories.csv")
    written["trajectory_meta"] = meta_path_for(written["trajectories"])
    written["metrics"] = write_json(out / "metrics.json", doc)
    table = out / "metrics.txt"
    files.write_atomic(table, banner + metrics.format_table(summary))
    written["table"] = table
    if with_figures:
        from orchestrator.view import figures  # matplotlib: ~0.8 s of import, only to draw

        for path in figures.write_figures(traj, out / "figures", dpi=dpi or figures.DPI):
            written[path.stem] = path
    return written
