"""What the figures and the Rerun view show of radio links and agents out: a real radio swarm
(``up``), its figures, its report and its ``.rrd`` read back; the pure functions on synthetic
records (agents out: the faults branch emits those events)."""

from __future__ import annotations

import collections
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w
from rerun.chunk import RrdReader

from orchestrator.commands.results import report
from orchestrator.record import recording
from orchestrator.view import planned_data, radio_data, radio_figures, rerun_log, view_data
from orchestrator.view import rerun_file as view
from orchestrator.view.view_data import EventRow, LinkSetting, NetworkChange, RunData, TopologyChange
from swarm.analysis.trajectory import Trajectory
from swarm.proto import swarm_pb2 as pb
from swarm.scenario.model import from_dict, load
from swarm.wire import keys
from tests.support import REPO, blueprint_names, live_view_of, no_orphans, up

pytestmark = pytest.mark.slow  # multi-process runs or module fixtures of several seconds each

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
ORCH = keys.ORCHESTRATOR_ID
RANGE = 2.4  # the V opens beyond it: the leader loses its followers (no spanning tree) from TREE_LOST_AT
TREE_LOST_AT = 200  # step (h = 1 ms): radio.toml's followers start behind their places and drive forward


def small_radio_table() -> dict:
    table = tomllib.loads((REPO / "scenarios" / "radio.toml").read_text())
    table["followers"] = table["followers"][:3]
    table["run"]["duration"] = 1.0
    table["network"]["radio"].update(range=RANGE, hysteresis=0.1)
    return table


@pytest.fixture(scope="module")
def radio_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    base = tmp_path_factory.mktemp("radio-view")
    scenario = base / "small-radio.toml"
    scenario.write_text(tomli_w.dumps(small_radio_table()))
    out = base / "run"
    done = up("--scenario", str(scenario), "--run", "rv-radio", "--out", str(out))
    assert done.returncode == 0, done.stdout + done.stderr
    no_orphans("rv-radio")
    return out


@pytest.fixture(scope="module")
def radio_data_of_run(radio_run: Path) -> RunData:
    return view_data.from_recording(radio_run / "run.mcap")


def _intervals_s(items: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Touching intervals merged."""
    out: list[tuple[float, float]] = []
    for a, b in sorted(items):
        if out and abs(out[-1][1] - a) < 1e-9:
            out[-1] = (out[-1][0], b)
        else:
            out.append((a, b))
    return out


# --- a real radio swarm -------------------------------------------------------------------------------


def test_up_writes_the_radio_figures(radio_run: Path) -> None:
    for name in ("fig11_radio_plan", "fig12_radio_links", "fig6_paths"):
        png = radio_run / "figures" / f"{name}.png"
        assert png.read_bytes()[:8] == PNG_MAGIC and png.stat().st_size > 10_000, name


def test_the_gaps_shaded_are_the_runs_time_without_spanning_tree(radio_run: Path, radio_data_of_run: RunData) -> None:
    data = radio_data_of_run
    doc = json.loads((radio_run / "metrics.json").read_text())["topology"]
    gaps = radio_data.spanning_tree_gaps(data.events, data.trajectory.n_steps)
    flat = [t for g in gaps for t in g.seconds(data.h)]
    assert gaps and flat == pytest.approx(
        [t for iv in _intervals_s([(g["from_s"], g["to_s"]) for g in doc["without_spanning_tree"]]) for t in iv]
    )
    fig = radio_figures.link_quality(data)
    assert [(s.t0, s.t1) for s in fig.spans] == [g.seconds(data.h) for g in gaps]
    assert sum(g.stop - g.start for g in gaps) * data.h == pytest.approx(doc["without_spanning_tree_s"])


def test_link_quality_is_the_announced_loss_of_the_links_up(radio_data_of_run: RunData, radio_run: Path) -> None:
    data = radio_data_of_run
    fig = radio_figures.link_quality(data)
    distance, loss = fig.panels
    assert distance.levels == ((RANGE, f"range {RANGE:g} m"), (RANGE + 0.1, f"range + hysteresis {RANGE + 0.1:g} m"))
    # Read the control plane again, independently: the topologies and the network updates announced.
    control = recording.control(radio_run / "run.mcap")
    topologies = [m.msg for m in control if isinstance(m.msg, pb.Topology)]
    updates = [m.msg for m in control if isinstance(m.msg, pb.NetworkUpdate)]
    ever = sorted({(min(e.src, e.dst), max(e.src, e.dst)) for t in topologies for e in t.edges})
    assert [s.label for s in loss.series] == [s.label for s in distance.series] == [f"{i}-{j}" for i, j in ever]
    for (i, j), line in zip(ever, loss.series, strict=True):
        for k, value in zip(line.index, line.y, strict=True):
            in_force = max((t for t in topologies if t.step <= k), key=lambda t: t.step)
            up_now = any({e.src, e.dst} == {i, j} for e in in_force.edges)
            if not up_now:
                assert np.isnan(value)
                continue
            announced = max((u for u in updates if u.step <= k), key=lambda u: u.step)
            (link,) = [x for x in announced.links if (x.src, x.dst) == (i, j)]
            assert value == link.loss
    # distances: the trajectory's positions
    traj = data.trajectory
    want = np.hypot(*(traj.z[ever[0][0]][:, :2] - traj.z[ever[0][1]][:, :2]).T)
    np.testing.assert_array_equal(distance.series[0].y, want[distance.series[0].index])


def test_the_plan_view_shows_the_links_in_force_at_each_instant(radio_data_of_run: RunData) -> None:
    data = radio_data_of_run
    plan = radio_figures.plan(data)
    assert plan.range == RANGE and plan.range_off == pytest.approx(RANGE + 0.1)
    assert [s.k for s in plan.snapshots] == [0, 333, 666, 999]
    for shot in plan.snapshots:
        (edges,) = radio_data.edges_at(data.topology, np.array([shot.k]))
        assert set(shot.links) == radio_data.pairs_of(edges)
        assert shot.spanning_tree == (shot.k < TREE_LOST_AT)
    assert len(plan.snapshots[0].links) > len(plan.snapshots[-1].links)


def test_report_of_a_radio_recording_writes_the_radio_figures(radio_run: Path, tmp_path: Path) -> None:
    assert report.main([str(radio_run / "run.mcap"), "--out", str(tmp_path), "--no-compare"]) == 0
    assert (tmp_path / "fig11_radio_plan.png").exists() and (tmp_path / "fig12_radio_links.png").exists()


def test_reference_draws_the_radio_figures_from_the_data_the_swarm_recorded(
    radio_run: Path, tmp_path: Path, radio_data_of_run: RunData
) -> None:
    """``reference --out`` writes fig11/fig12 from its planner's decisions, which are what the lockstep
    swarm announced and recorded: the same graphs, link impairments and Assumption-6 gaps."""
    from orchestrator.commands.run import reference as reference_cli
    from orchestrator.conduct import reference

    scenario = radio_run.parent / "small-radio.toml"
    assert reference_cli.main(["--scenario", str(scenario), "--out", str(tmp_path)]) == 0
    assert (tmp_path / "figures" / "fig11_radio_plan.png").read_bytes().startswith(PNG_MAGIC)
    assert (tmp_path / "figures" / "fig12_radio_links.png").read_bytes().startswith(PNG_MAGIC)
    sc = load(scenario)
    result = reference.run(sc)
    planned, recorded = planned_data.from_decisions(sc, result.trajectory, result.decisions), radio_data_of_run
    assert planned.topology == recorded.topology and len(planned.topology) > 2
    assert planned.network == recorded.network and len(planned.network) > 1
    n = sc.n_steps
    assert radio_data.spanning_tree_gaps(planned.events, n) == radio_data.spanning_tree_gaps(recorded.events, n)
    assert radio_data.spanning_tree_gaps(planned.events, n)  # the V opens beyond the range
    plan, rec_plan = radio_figures.plan(planned), radio_figures.plan(recorded)
    assert [(s.k, s.links, s.spanning_tree) for s in plan.snapshots] == [
        (s.k, s.links, s.spanning_tree) for s in rec_plan.snapshots
    ]


def rrd_columns(path: Path) -> tuple[collections.Counter[str], dict[str, dict[str, list]]]:
    """Temporal rows per entity, and every temporal column's values (concatenated over chunks)."""
    rows: collections.Counter[str] = collections.Counter()
    cols: dict[str, dict[str, list]] = collections.defaultdict(lambda: collections.defaultdict(list))
    for chunk in RrdReader(path).stream().to_chunks():
        if chunk.is_static:
            continue
        rows[chunk.entity_path] += chunk.num_rows
        batch = chunk.to_record_batch()
        for field in batch.schema:
            cols[chunk.entity_path][field.name] += batch.column(field.name).to_pylist()
    return rows, cols


def test_the_rrd_shows_range_link_quality_and_assumption_6(
    radio_run: Path, radio_data_of_run: RunData, tmp_path: Path
) -> None:
    conv = view.convert(radio_run / "run.mcap", tmp_path / "radio.rrd")
    rows, cols = rrd_columns(conv.rrd)
    data = radio_data_of_run
    frames = len(rerun_log.frame_steps(data.trajectory.n_steps, data.h, 50.0))
    assert rows["/map/radio_range"] == rows["/map/robots"] == frames
    halves = [hs for frame in cols["/map/radio_range"]["Ellipses2D:half_sizes"] for hs in frame]
    assert len(halves) == 4 * frames and all(hs == pytest.approx([RANGE, RANGE]) for hs in halves)
    # map links coloured by loss: the loss of link 0-1 at frame 0 gives the colour of its segment
    assert "LineStrips2D:colors" in cols["/map/links"]
    ever = radio_data.pairs_ever_up(data.topology)
    for pair in ever:
        name = f"{pair[0]}_{pair[1]}"
        assert rows[f"/radio/distance/{name}"] == frames and rows[f"/radio/loss/{name}"] >= 2
    series = radio_data.link_loss(data.topology, data.network)
    assert rows["/graph"] == len(data.topology) + series.steps.size  # the edges, then link_loss at every change
    assert sum(len(v) for v in cols["/graph"]["link_loss"] if v) == sum(
        len(e) for e in radio_data.edges_at(data.topology, series.steps)
    )
    tree = cols["/status/spanning_tree"]
    assert [v[0] for v in tree["Scalars:scalars"]] == [1.0, 0.0, 0.0] and tree["step"] == [0, TREE_LOST_AT, 999]
    names = blueprint_names(conv.rrd)
    assert "Radio links" in names and "announced packet loss of each radio link (1: link down)" in names


def test_the_live_view_of_a_radio_swarm_draws_the_range_and_the_links_quality(tmp_path: Path) -> None:
    scenario = tmp_path / "scenario.toml"
    scenario.write_text(tomli_w.dumps(small_radio_table()))
    rrd = live_view_of("rv-live", scenario, tmp_path)
    rows, cols = rrd_columns(rrd)
    assert 0 < rows["/map/radio_range"] == rows["/map/robots"]
    assert all(
        hs == pytest.approx([RANGE, RANGE])
        for frame in cols["/map/radio_range"]["Ellipses2D:half_sizes"]
        for hs in frame
    )
    assert rows["/radio/distance/0_1"] > 0 and rows["/radio/loss/0_1"] > 0  # 0-1 is up at the start
    tree = cols["/status/spanning_tree"]
    # lost at TREE_LOST_AT for good (later events: more followers unreachable)
    assert {v[0] for v in tree["Scalars:scalars"]} == {0.0} and tree["step"][0] == TREE_LOST_AT


# --- agents out: synthetic records ------------------------------------------------------------------------


def _trajectory(n: int, h: float = 0.01) -> Trajectory:
    agents = (0, 1, 2, 3)
    tr = Trajectory.allocate(
        h, n, agents, dict.fromkeys(agents, "wmr"), {i: [0.0, 0.0] for i in agents[1:]}, dict.fromkeys(agents, 4), 4, 2
    )
    for i in agents:
        tr.x[i][:] = [float(i), 0.0, 1.0, 0.0]
        tr.z[i][:] = [float(i), 0.0, 1.0, 0.0]
    tr.sigma[:] = 0
    return tr


def _events() -> list[EventRow]:
    return [
        EventRow(0, ORCH, "plan", "holds"),
        EventRow(20, ORCH, "out", "agent 2 out (crash) from step 20", (2,)),
        EventRow(
            20,
            ORCH,
            "assumption-6",
            "no spanning tree rooted at the leader from step 20 (Assumption 6): followers [3] unreachable",
        ),
        EventRow(30, 2, "out", "an agent's own event is not the orchestrator's", (2,)),
        EventRow(40, ORCH, "assumption-6", "spanning tree rooted at the leader again from step 40 (Assumption 6)"),
        EventRow(50, ORCH, "back", "agent 2 back from step 50", (2,)),
        EventRow(70, ORCH, "out", "agent 3 out (isolate) from step 70", (3,)),
        EventRow(
            80,
            ORCH,
            "assumption-6",
            "no spanning tree rooted at the leader from step 80 (Assumption 6): followers [1] unreachable",
        ),
    ]


def test_out_intervals_and_gaps_from_the_events() -> None:
    evs = _events()
    out = radio_data.out_intervals(evs, 100)
    assert {a: [(iv.start, iv.stop) for iv in ivs] for a, ivs in out.items()} == {2: [(20, 50)], 3: [(70, 100)]}
    assert [(g.start, g.stop) for g in radio_data.spanning_tree_gaps(evs, 100)] == [(20, 40), (80, 100)]
    flags = radio_data.present(out, [1, 2, 3], 100)
    assert flags[1].all() and flags[2][19] == 1 and not flags[2][20:50].any() and flags[2][50] == 1
    assert not flags[3][70:].any()


def test_link_loss_is_the_announced_loss_while_up_nan_while_down() -> None:
    topo = [
        TopologyChange(0, 0, "a", ((1, 0, 1.0), (2, 1, 1.0), (1, 2, 1.0))),
        TopologyChange(10, 1, "b", ((1, 0, 1.0),)),
    ]
    net = [
        NetworkChange(0, (LinkSetting(0, 1, 0, 0, 0.1), LinkSetting(1, 2, 0, 0, 0.3)), 0.0),
        NetworkChange(5, (LinkSetting(0, 1, 0, 0, 0.2), LinkSetting(1, 2, 0, 0, 0.4)), 0.0),
    ]
    series = radio_data.link_loss(topo, net)
    assert series.steps.tolist() == [0, 5, 10]
    assert series.values[(0, 1)].tolist() == [0.1, 0.2, 0.2]
    assert series.values[(1, 2)][:2].tolist() == [0.3, 0.4] and np.isnan(series.values[(1, 2)][2])
    assert radio_data.loss_at(series, (1, 2), 7) == 0.4 and np.isnan(radio_data.loss_at(series, (1, 2), 12))


def test_a_run_without_radio_shows_the_agents_out(tmp_path: Path) -> None:
    sc = load(REPO / "scenarios" / "paper.toml")
    data = RunData(sc, _trajectory(100), events=_events())
    (plan, fig) = radio_figures.radio_figure_data(data)
    assert fig.name == "fig12_agents_out" and plan.range is None
    assert [s.label for s in fig.spans] == ["no spanning tree (Assumption 6)"] * 2 + ["agent 2 out", "agent 3 out"]
    assert [t for s in fig.spans for t in (s.t0, s.t1)] == pytest.approx([0.2, 0.4, 0.8, 1.0, 0.2, 0.5, 0.7, 1.0])
    assert fig.spans[2].color != fig.spans[3].color  # one shade per agent
    assert [shot.out for shot in plan.snapshots] == [(), (2,), (), (3,)]  # steps 0, 33, 66, 99
    written = radio_figures.write_radio_figures(data, tmp_path, dpi=40)
    assert [p.name for p in written] == ["fig11_agents_out_plan.png", "fig12_agents_out.png"]
    # and a run with neither radio links nor agents out has none
    assert radio_figures.radio_figure_data(RunData(sc, _trajectory(100), events=_events()[:1])) == []


def test_the_rrd_of_a_run_with_agents_out_has_their_status(tmp_path: Path) -> None:
    import uuid

    import rerun as rr

    from orchestrator.view.rerun_layout import APP_ID, blueprint

    sc = from_dict(small_radio_table(), "radio.toml")
    data = RunData(sc, _trajectory(100), events=_events())
    path = tmp_path / "out.rrd"
    rec = rr.RecordingStream(APP_ID, recording_id=uuid.uuid4())
    rec.save(path, default_blueprint=blueprint(rerun_log.view_spec(sc, data.trajectory, data.events)))
    rerun_log.log_run(rec, data)
    rec.flush()
    rec.disconnect()
    rows, cols = rrd_columns(path)
    two = cols["/status/present/2"]
    assert two["step"] == [0, 20, 50, 99] and [v[0] for v in two["Scalars:scalars"]] == [1.0, 0.0, 1.0, 1.0]
    three = cols["/status/present/3"]
    assert three["step"] == [0, 70, 99] and [v[0] for v in three["Scalars:scalars"]] == [1.0, 0.0, 0.0]
    assert "/status/present/1" not in rows  # never out
    events = cols["/events/orchestrator"]
    log = {t[0]: lv[0] for t, lv in zip(events["TextLog:text"], events["TextLog:level"], strict=True)}
    assert log["[orchestrator] out: agent 2 out (crash) from step 20"] == "WARN"
    assert log["[orchestrator] back: agent 2 back from step 50"] == "INFO"
    assert (
        log["[orchestrator] assumption-6: spanning tree rooted at the leader again from step 40 (Assumption 6)"]
        == "WARN"
    )
