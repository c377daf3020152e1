"""Entity paths, colours and the Rerun blueprint shared by the recording converter and the live view.

Entity tree (timelines: ``sim`` = simulation time ``k h`` as a duration, ``step`` = ``k``)::

    map/robots              Points2D     the robots, instance i = agent i (0 = leader), labelled
    map/headings            Arrows2D     heading phi_i (WMR) or velocity direction (integrators)
    map/trails              LineStrips2D the last few seconds of every robot's path
    map/leader_path         LineStrips2D the leader's whole path (static, converter only)
    map/formation           LineStrips2D the desired shape: leader -> z_0 + p_i (section 6, Fig. 6)
    map/targets             Points2D     the desired positions z_0 + p_i of the followers
    map/links               LineStrips2D the communication graph in force, drawn between the robots
                                         (radio runs: coloured by the link's announced loss, green..red)
    map/radio_range         Ellipses2D   radio runs: the range around every robot in the swarm
    graph                   GraphNodes/GraphEdges  G_sigma(t): j -> i when i receives from j
                                         (radio runs: + link_loss, the announced loss of each edge)
    errors/<e>/<i>          Scalars      e in ex, ey (m), ev (m/s), ephi (rad) of follower i (Figs. 3-5)
    bands/upper|lower       Scalars      the paper's +-0.02 band of Fig. 3
    sliding/S<c>/<i>        Scalars      component c of S_i, eq. (9) (Fig. 7)
    inputs/u<c>/<i>         Scalars      control input c applied by follower i
    topology/sigma          Scalars      sigma(t), 1-based like the paper's Fig. 2
    network/<what>/<link>   Scalars      impairments applied (delay, jitter in ms; loss probability)
    links/<what>/<link>     Scalars      what each follower measured on each link (age in ms, loss)
    radio/distance/<i>_<j>  Scalars      radio runs: distance of every pair ever linked (m), and
    radio/range, range_off  Scalars      the range and the range + hysteresis
    radio/loss/<i>_<j>      Scalars      the loss announced for the link i -> j (1 while it is down)
    status/spanning_tree    Scalars      1 while the leader reaches every present follower (Assumption 6)
    status/present/<i>      Scalars      1 while agent i is in the swarm, 0 while it is out
    events/<sender>         TextLog      subscribe / unsubscribe / switch / network / fault / out / back ...
    run                     TextDocument scenario, controller, impairments

The blueprint puts the map, the graph, sigma and the event log on the left, and the tabs on the
right: the errors (with the bands and a zoom on them), the sliding variables and inputs, the network,
the radio links and agents out (radio runs and runs with agents out), the profile.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import rerun.blueprint as rrb

from agents.profile import SHARES
from swarm.analysis.metrics import PAPER_BAND

APP_ID = "swarm"  # the Rerun application id of every recording the project writes
SIM = "sim"
STEP = "step"
LEADER_COLOR = (240, 190, 40)
FOLLOWER_COLORS = (
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
)
BAND_COLOR = (160, 160, 160)
GAP_COLOR = (214, 39, 40)
LINK_COLOR = (170, 170, 170, 150)
PIN_COLOR = (240, 190, 40, 170)
ERROR_NAMES = {
    "ex": "X position error e_x (m)",
    "ey": "Y position error e_y (m)",
    "ev": "velocity error e_v (m/s)",
    "ephi": "yaw error e_phi (rad)",
}


def color(i: int) -> tuple[int, int, int]:
    """The colour of agent ``i`` everywhere (map, graph, plots)."""
    return LEADER_COLOR if i == 0 else FOLLOWER_COLORS[(i - 1) % len(FOLLOWER_COLORS)]


def agent_name(i: int) -> str:
    return "leader" if i == 0 else f"i = {i}"


def sender_name(sender: int) -> str:
    return "orchestrator" if sender >= 65535 else f"agent_{sender}"


def link_name(src: int, dst: int) -> str:
    return f"{src}_to_{dst}"


# --- entity paths -------------------------------------------------------------------------------


ROBOTS = "map/robots"
HEADINGS = "map/headings"
TRAILS = "map/trails"
LEADER_PATH = "map/leader_path"
FORMATION = "map/formation"
TARGETS = "map/targets"
MAP_LINKS = "map/links"
GRAPH = "graph"
SIGMA = "topology/sigma"
BAND_UPPER = "bands/upper"
BAND_LOWER = "bands/lower"
RUN_INFO = "run"


def error(name: str, i: int) -> str:
    return f"errors/{name}/{i}"


def sliding(c: int, i: int) -> str:
    return f"sliding/S{c + 1}/{i}"


def control_input(c: int, i: int) -> str:
    return f"inputs/u{c + 1}/{i}"


def network(what: str, link: str) -> str:
    return f"network/{what}/{link}"


def measured(what: str, link: str) -> str:
    return f"links/{what}/{link}"


MAP_RANGE = "map/radio_range"
RADIO_RANGE = "radio/range"
RADIO_RANGE_OFF = "radio/range_off"
SPANNING_TREE = "status/spanning_tree"


def radio(what: str, pair: tuple[int, int]) -> str:
    """``radio/<what>/<i>_<j>``: what = distance or loss of the radio pair ``i < j``."""
    return f"radio/{what}/{pair[0]}_{pair[1]}"


def present(i: int) -> str:
    return f"status/present/{i}"


def loss_color(loss: float) -> tuple[int, int, int, int]:
    """Green (no loss) through yellow to red (every packet lost); grey if unknown."""
    if not math.isfinite(loss):
        return (150, 150, 150, 150)
    p = min(1.0, max(0.0, loss))
    red = int(round(40 + 215 * min(1.0, 2 * p)))
    green = int(round(190 * min(1.0, 2 * (1 - p)) + 10))
    return (red, green, 40, 220)


def events(sender: int) -> str:
    return f"events/{sender_name(sender)}"


PROFILE_SHARES = SHARES
"""The shares of an agent's loop drawn in the Profile tab (see :mod:`agents.profile`)."""


def profile(share: str, i: int) -> str:
    return f"profile/{share}/{i}"


def node_positions(n_agents: int) -> list[tuple[float, float]]:
    """Fixed graph-view layout: the leader on top, the followers on a circle below it."""
    out = [(0.0, -100.0)]
    m = n_agents - 1
    for n in range(m):
        a = math.pi / 2 + 2 * math.pi * (n + 1) / (m + 1)
        out.append((100.0 * math.cos(a), -100.0 * math.sin(a)))
    return out


# --- the blueprint ------------------------------------------------------------------------------


@dataclass(frozen=True)
class ViewSpec:
    """What the blueprint needs to know about a run."""

    followers: tuple[int, ...]
    input_names: tuple[str, ...]  # the followers' control inputs, e.g. ("ua", "uw")
    has_speed: bool  # ev is defined (not for single integrators)
    has_heading: bool  # ephi is defined
    band: float = PAPER_BAND
    radio: bool = False  # radio links: the Radio tab with distances and link losses
    out: bool = False  # agents out during the run: their status in the Radio tab


def _series(name: str, contents: Sequence[str], zoom: float | None = None) -> rrb.TimeSeriesView:
    axis = rrb.ScalarAxis(range=(-zoom, zoom), zoom_lock=False) if zoom else None
    return rrb.TimeSeriesView(
        name=name, origin="/", contents=list(contents), axis_y=axis, plot_legend=rrb.PlotLegend(visible=True)
    )


def _errors_tab(spec: ViewSpec) -> rrb.Grid:
    bands = "+ /bands/**"
    zoom = 3.0 * spec.band
    views = [
        _series(ERROR_NAMES["ex"], ["+ /errors/ex/**", bands]),
        _series(ERROR_NAMES["ey"], ["+ /errors/ey/**", bands]),
        _series(f"e_x near the +-{spec.band:g} band", ["+ /errors/ex/**", bands], zoom=zoom),
        _series(f"e_y near the +-{spec.band:g} band", ["+ /errors/ey/**", bands], zoom=zoom),
    ]
    if spec.has_speed:
        views.append(_series(ERROR_NAMES["ev"], ["+ /errors/ev/**"]))
    if spec.has_heading:
        views.append(_series(ERROR_NAMES["ephi"], ["+ /errors/ephi/**"]))
    return rrb.Grid(*views, grid_columns=2, name="Errors")


def _control_tab(spec: ViewSpec) -> rrb.Grid:
    views = []
    for c in range(len(spec.input_names)):
        views.append(_series(f"sliding variable S_i,{c + 1} (eq. 9)", [f"+ /sliding/S{c + 1}/**"]))
    for c, name in enumerate(spec.input_names):
        views.append(_series(f"control input {name}", [f"+ /inputs/u{c + 1}/**"]))
    return rrb.Grid(*views, grid_columns=2, name="Sliding variables & inputs")


def _network_tab() -> rrb.Vertical:
    return rrb.Vertical(
        _series(
            "applied delay / jitter / own-measurement delay (ms)",
            ["+ /network/delay_ms/**", "+ /network/jitter_ms/**", "+ /network/self_delay_ms/**"],
        ),
        _series("applied loss probability", ["+ /network/loss/**"]),
        _series("measured mean sample age since wiring (ms)", ["+ /links/age_ms/**"]),
        _series("measured loss per telemetry batch", ["+ /links/loss/**"]),
        name="Network",
    )


def _radio_tab(spec: ViewSpec) -> rrb.Vertical:
    views = [_series("in the swarm (1) or out (0); spanning tree rooted at the leader (1)", ["+ /status/**"])]
    if spec.radio:
        views = [
            _series(
                "distance between the robots of every radio pair (m), range, range + hysteresis",
                ["+ /radio/distance/**", f"+ /{RADIO_RANGE}", f"+ /{RADIO_RANGE_OFF}"],
            ),
            _series("announced packet loss of each radio link (1: link down)", ["+ /radio/loss/**"]),
            *views,
        ]
    return rrb.Vertical(*views, name="Radio & agents out" if spec.out else "Radio links")


def _profile_tab() -> rrb.Grid:
    groups = [
        ("waiting for neighbours (% of wall time)", ["wait_neighbours"]),
        ("held at grants and holds (%)", ["wait_grant"]),
        ("controller and FMU (%)", ["controller", "plant"]),
        ("encode, publish, decode (%)", ["encode", "publish", "decode"]),
        ("control plane, telemetry, other, sleep (%)", ["control", "telemetry", "other", "sleep"]),
        ("process CPU (% of one core)", ["cpu"]),
    ]
    return rrb.Grid(
        *(_series(name, [f"+ /profile/{share}/**" for share in shares]) for name, shares in groups),
        grid_columns=2,
        name="Profile",
    )


def blueprint(spec: ViewSpec) -> rrb.Blueprint:
    """The designed layout (see the module docstring)."""
    left = rrb.Vertical(
        rrb.Spatial2DView(name="Map: robots, trails, formation, links in force", origin="/map"),
        rrb.Horizontal(
            rrb.GraphView(name="Communication graph G_sigma", origin="/graph"),
            rrb.Vertical(
                _series("topology index sigma(t)", ["+ /topology/**"]),
                rrb.Tabs(
                    rrb.TextLogView(name="Events", origin="/events"),
                    rrb.TextDocumentView(name="Run", origin="/run"),
                ),
                row_shares=[1, 2],
            ),
            column_shares=[1, 1],
        ),
        row_shares=[3, 2],
    )
    radio_tab = [_radio_tab(spec)] if spec.radio or spec.out else []
    right = rrb.Tabs(_errors_tab(spec), _control_tab(spec), _network_tab(), *radio_tab, _profile_tab(), active_tab=0)
    return rrb.Blueprint(
        rrb.Horizontal(left, right, column_shares=[2, 3]),
        rrb.TimePanel(timeline=SIM, state="expanded"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
    )
