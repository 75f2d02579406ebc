"""A scenario viewer for decision changes, one chart per chosen (run, scenario, route); no paper figure.

Pick rule (sql/queries/figure_viewer_pick.sql): routes whose offline selection differs between the
arms at tau = 1 m, lambda = 1, unit footprint and 6 s, largest |regret_control - regret_joint| first.
Each chart has two panels with the same map, AV modes (opacity = p_m) and route candidates, and the
joint's and the control's selections highlighted; the traffic modes' opacity is the conditioned weight
w_m(c) of the learned joint at its selection (left) and of the product control at its selection (right).
Both axes share one metre scale (square domain on a square panel). A third panel shows the traffic
the outcomes are scored against: every actor's recorded future (grey) and, where the warehouse has
reactive outcomes, the reactive rollout answering each arm's selection (dashed, in the arm's colour;
only actors whose reactive future leaves the recorded one are drawn, `reactive_traffic_paths`).
"""

from __future__ import annotations

from dataclasses import dataclass

import altair as alt
import duckdb
import polars as pl

from figures.query import column_range, require_columns, run_figure_query, run_scenario_run_query
from figures.style import ARM_COLORS, configure, run_label
from records.choices import Arm

DEFAULT_N_VIEWS = 3
PANEL_PX = 380
PAD_M = 4.0
PICK_COLUMNS = (
    "run_id",
    "train_size",
    "seed",
    "scenario_id",
    "route_id",
    "setting_id",
    "regret_joint",
    "regret_control",
    "joint_candidate_id",
    "control_candidate_id",
)
POINT_COLUMNS = ("point_index", "x_m", "y_m")
LAYERS = {  # legend entry -> colour; drawing order follows the chart's layers
    "drivable area": "#d9d9d9",
    "lane boundary": "#a6a6a6",
    "lane centerline": "#cfcfcf",
    "crosswalk": "#c49a6c",
    "traffic mode": "#6a3d9a",
    "AV mode": "#17becf",
    "candidate": "#8c8c8c",
    "joint selection": ARM_COLORS["joint"],
    "control selection": ARM_COLORS["control"],
    "recorded traffic": "#525252",
    "reactive traffic (joint selection)": ARM_COLORS["joint"],
    "reactive traffic (control selection)": ARM_COLORS["control"],
}
TRAFFIC_LAYER = {  # figure_viewer_traffic.traffic -> legend entry
    "recorded": "recorded traffic",
    "reactive_joint": "reactive traffic (joint selection)",
    "reactive_control": "reactive traffic (control selection)",
}
MAP_KIND_LAYER = {
    "drivable_area": "drivable area",
    "lane_boundary": "lane boundary",
    "lane_centerline": "lane centerline",
    "crosswalk": "crosswalk",
}


@dataclass(frozen=True)
class DecisionChange:
    """One picked decision change and everything the viewer draws for it (points in the AV frame)."""

    pick: dict  # one row of figure_viewer_pick (PICK_COLUMNS)
    map_points: pl.DataFrame  # element_id, kind, point_index, x_m, y_m
    candidate_points: pl.DataFrame  # candidate_id, joint_selected, control_selected, point_index, x_m, y_m
    forecast_points: pl.DataFrame  # mode, track_id, is_av, p, weight_joint, weight_control, point_index, ...
    traffic_points: pl.DataFrame | None = None  # traffic ('recorded', 'reactive_joint', ...), track_id, ...


def query_decision_changes(
    con: duckdb.DuckDBPyConnection, n_views: int = DEFAULT_N_VIEWS
) -> list[DecisionChange]:
    """The first `n_views` decision changes at the base setting (pick rule), each with what is drawn."""
    if n_views < 1:
        raise ValueError(f"scenario viewer: n_views must be >= 1, got {n_views}")
    picks = run_figure_query(con, "figure_viewer_pick", {"limit": n_views})
    changes = []
    for pick in picks.iter_rows(named=True):
        ids = {"scenario_id": pick["scenario_id"], "route_id": pick["route_id"]}
        chosen = {
            "joint_candidate_id": pick["joint_candidate_id"],
            "control_candidate_id": pick["control_candidate_id"],
        }
        changes.append(
            DecisionChange(
                pick=pick,
                map_points=run_figure_query(con, "figure_viewer_map", {"scenario_id": pick["scenario_id"]}),
                candidate_points=run_figure_query(con, "figure_viewer_candidates", {**ids, **chosen}),
                forecast_points=run_scenario_run_query(
                    con,
                    "figure_viewer_forecast",
                    {"run_id": pick["run_id"], "setting_id": pick["setting_id"], **ids, **chosen},
                ),
                traffic_points=run_figure_query(
                    con, "figure_viewer_traffic", {"scenario_id": pick["scenario_id"], **chosen}
                ),
            )
        )
    return changes


def square_domain_m(*frames: pl.DataFrame, pad_m: float = PAD_M) -> tuple[list[float], list[float]]:
    """X and y domains of equal span around the points of `frames`, so one metre is one length on both."""
    drawn = [f.select(pl.col("x_m", "y_m").cast(pl.Float64)) for f in frames if f.height]
    if not drawn:
        raise ValueError("scenario viewer: nothing to draw (no candidate or forecast points)")
    points = pl.concat(drawn)
    (x0, x1), (y0, y1) = (column_range(points, c, "scenario viewer") for c in ("x_m", "y_m"))
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    half = max(x1 - x0, y1 - y0) / 2 + pad_m
    return [cx - half, cx + half], [cy - half, cy + half]


def _color() -> alt.Color:
    return alt.Color("layer:N", title=None, scale=alt.Scale(domain=list(LAYERS), range=list(LAYERS.values())))


def _panel(change: DecisionChange, arm: Arm, x_dom: list[float], y_dom: list[float]) -> alt.LayerChart:
    x = alt.X("x_m:Q", title="x (m, AV frame)", scale=alt.Scale(domain=x_dom, nice=False))
    y = alt.Y("y_m:Q", title="y (m, AV frame)", scale=alt.Scale(domain=y_dom, nice=False))
    order = alt.Order("point_index:Q")
    map_data = change.map_points.with_columns(
        pl.col("kind")
        .replace_strict(MAP_KIND_LAYER, default="lane boundary", return_dtype=pl.String)
        .alias("layer")
    )
    lanes = (
        alt.Chart(map_data)
        .mark_line(clip=True, strokeWidth=1)
        .encode(
            x=x,
            y=y,
            order=order,
            detail="element_id:N",
            color=_color(),
            strokeDash=alt.condition("datum.kind == 'lane_centerline'", alt.value([4, 4]), alt.value([1, 0])),
        )
    )
    fc = change.forecast_points.with_columns(
        pl.format("{}/{}", pl.col("track_id"), pl.col("mode")).alias("path"),
        pl.col(f"weight_{arm}").alias("weight"),
        pl.when(pl.col("is_av")).then(pl.lit("AV mode")).otherwise(pl.lit("traffic mode")).alias("layer"),
    )
    weight_scale = alt.Scale(domain=[0, 1], range=[0.05, 1])
    traffic = (
        alt.Chart(fc.filter(~pl.col("is_av")))
        .mark_line(clip=True, strokeWidth=2)
        .encode(
            x=x,
            y=y,
            order=order,
            detail="path:N",
            color=_color(),
            opacity=alt.Opacity("weight:Q", title=f"traffic weight w_m(c), {arm}", scale=weight_scale),
            tooltip=["track_id:N", "mode:Q", alt.Tooltip("weight:Q", format=".3f")],
        )
    )
    now = (
        alt.Chart(fc.filter(~pl.col("is_av") & (pl.col("point_index") == 0) & (pl.col("mode") == 0)))
        .mark_point(clip=True, filled=True, size=30, shape="square")
        .encode(x=x, y=y, color=_color())
    )
    av = (
        alt.Chart(fc.filter(pl.col("is_av")))
        .mark_line(clip=True, strokeWidth=2)
        .encode(
            x=x,
            y=y,
            order=order,
            detail="path:N",
            color=_color(),
            opacity=alt.Opacity("p:Q", scale=weight_scale, legend=None),
            tooltip=["mode:Q", alt.Tooltip("p:Q", format=".3f")],
        )
    )
    cand = change.candidate_points.with_columns(
        pl.when(pl.col("joint_selected"))
        .then(pl.lit("joint selection"))
        .when(pl.col("control_selected"))
        .then(pl.lit("control selection"))
        .otherwise(pl.lit("candidate"))
        .alias("layer")
    )
    others = (
        alt.Chart(cand.filter(pl.col("layer") == "candidate"))
        .mark_line(clip=True, strokeWidth=1)
        .encode(x=x, y=y, order=order, detail="candidate_id:N", color=_color(), tooltip=["candidate_id:N"])
    )
    selected = (
        alt.Chart(cand.filter(pl.col("layer") != "candidate"))
        .mark_line(clip=True, strokeWidth=3.5, point=alt.OverlayMarkDef(size=25, filled=True))
        .encode(
            x=x,
            y=y,
            order=order,
            detail="candidate_id:N",
            color=_color(),
            tooltip=["candidate_id:N", "layer:N"],
        )
    )
    title = {
        "joint": "Learned joint: w_m(c) at the joint's selection",
        "control": "Product control: w_m(c) at the control's selection",
    }[arm]
    # LayerChart, not alt.layer: no layer has a facet channel, and alt.layer is typed as maybe a FacetChart
    return alt.LayerChart(layer=[lanes, traffic, now, av, others, selected]).properties(
        width=PANEL_PX, height=PANEL_PX, title=title
    )


def _traffic_panel(change: DecisionChange, x_dom: list[float], y_dom: list[float]) -> alt.LayerChart:
    """Recorded traffic and each arm's reactive rollout, with both selections, on the same map."""
    x = alt.X("x_m:Q", title="x (m, AV frame)", scale=alt.Scale(domain=x_dom, nice=False))
    y = alt.Y("y_m:Q", title="y (m, AV frame)", scale=alt.Scale(domain=y_dom, nice=False))
    order = alt.Order("point_index:Q")
    assert change.traffic_points is not None
    traffic = change.traffic_points.with_columns(
        pl.col("traffic").replace_strict(TRAFFIC_LAYER, return_dtype=pl.String).alias("layer"),
        pl.format("{}/{}", pl.col("traffic"), pl.col("track_id")).alias("path"),
    )
    lanes = (
        alt.Chart(change.map_points.filter(pl.col("kind") != "drivable_area"))
        .mark_line(clip=True, strokeWidth=1, color=LAYERS["lane centerline"])
        .encode(x=x, y=y, order=order, detail="element_id:N")
    )
    recorded = (
        alt.Chart(traffic.filter(pl.col("traffic") == "recorded"))
        .mark_line(clip=True, strokeWidth=2, point=alt.OverlayMarkDef(size=12, filled=True))
        .encode(x=x, y=y, order=order, detail="path:N", color=_color(), tooltip=["track_id:N", "layer:N"])
    )
    reactive = (
        alt.Chart(traffic.filter(pl.col("traffic") != "recorded"))
        .mark_line(clip=True, strokeWidth=2.5, strokeDash=[6, 3], point=alt.OverlayMarkDef(size=12))
        .encode(x=x, y=y, order=order, detail="path:N", color=_color(), tooltip=["track_id:N", "layer:N"])
    )
    cand = change.candidate_points.filter(pl.col("joint_selected") | pl.col("control_selected")).with_columns(
        pl.when(pl.col("joint_selected"))
        .then(pl.lit("joint selection"))
        .otherwise(pl.lit("control selection"))
        .alias("layer")
    )
    selected = (
        alt.Chart(cand)
        .mark_line(clip=True, strokeWidth=3.5)
        .encode(x=x, y=y, order=order, detail="candidate_id:N", color=_color(), tooltip=["candidate_id:N"])
    )
    n_reactive = traffic.filter(pl.col("traffic") != "recorded")["path"].n_unique()
    title = (
        "Traffic: recorded (solid) and reactive to each selection (dashed)"
        if n_reactive
        else "Traffic: recorded (no actor reacts differently to either selection)"
    )
    return alt.LayerChart(layer=[lanes, recorded, reactive, selected]).properties(
        width=PANEL_PX, height=PANEL_PX, title=title
    )


def _reactive_note(pick: dict) -> str:
    joint, control = pick.get("reactive_regret_joint"), pick.get("reactive_regret_control")
    if joint is None or control is None:
        return "no reactive outcomes in this warehouse"
    return f"reactive regret joint {joint:.3f}, control {control:.3f}"


def scenario_viewer_chart(change: DecisionChange) -> alt.HConcatChart:
    """Equal-scale panels (joint weights | control weights | recorded and reactive traffic) of one change."""
    require_columns(pl.DataFrame([change.pick]), PICK_COLUMNS, "scenario viewer")
    for frame, name in (
        (change.map_points, "map"),
        (change.candidate_points, "candidates"),
        (change.forecast_points, "forecast"),
    ):
        require_columns(frame, POINT_COLUMNS, f"scenario viewer ({name})")
    x_dom, y_dom = square_domain_m(change.candidate_points, change.forecast_points.filter(pl.col("is_av")))
    pick = change.pick
    panels = [_panel(change, "joint", x_dom, y_dom), _panel(change, "control", x_dom, y_dom)]
    if change.traffic_points is not None and change.traffic_points.height:
        require_columns(
            change.traffic_points, ("traffic", "track_id", *POINT_COLUMNS), "scenario viewer (traffic)"
        )
        panels.append(_traffic_panel(change, x_dom, y_dom))
    chart = (
        alt.hconcat(*panels)
        .properties(
            title=alt.TitleParams(
                f"Decision change: {run_label(pick['train_size'], pick['seed'])}, "
                f"scenario {pick['scenario_id']}",
                subtitle=[
                    f"route {pick['route_id']} at {pick['setting_id']}; recorded-trajectory regret "
                    f"joint {pick['regret_joint']:.3f}, control {pick['regret_control']:.3f}; "
                    + _reactive_note(pick),
                    f"joint selects {pick['joint_candidate_id']}, "
                    f"control selects {pick['control_candidate_id']}; "
                    "AV-mode opacity = p_m; traffic-mode opacity = that panel's w_m(c)",
                ],
            )
        )
        .resolve_scale(opacity="independent")
    )
    return configure(chart)


def build_scenario_viewers(
    con: duckdb.DuckDBPyConnection, n_views: int = DEFAULT_N_VIEWS
) -> list[tuple[alt.HConcatChart, DecisionChange]]:
    """Charts of the first `n_views` decision changes (none when no selection changed)."""
    return [(scenario_viewer_chart(change), change) for change in query_decision_changes(con, n_views)]
