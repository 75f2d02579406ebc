"""The known-truth figure: does what the study finds follow the dependence the world holds?

Three panels against the synthetic world's coupling, one line per forecaster kind: the regret
contrast (control minus joint) with its crossed 95% interval, the offline selection-change rate with
its interval, both at the base setting and pooled over a group's runs (`python -m analysis.known_truth`
writes them to `intervals`), and the mean mutual information between the AV's and the traffic's
outcome in the oracle's joint, the dependence actually present.
"""

from __future__ import annotations

import altair as alt
import duckdb
import polars as pl

from figures.query import require_columns, run_figure_query
from figures.style import configure

COLUMNS = ("measure", "world_coupling", "forecaster_kind", "estimate", "lo", "hi")
MEASURES = {
    "regret_diff": "Regret difference (control − joint)",
    "selection_change_rate": "Offline selection-change rate",
    "mutual_information_bits": "Oracle's AV–traffic mutual information (bits)",
}
KIND_COLORS = {"oracle": "#2ca02c", "learned": "#1f77b4", "external": "#9467bd"}


def query_known_truth(con: duckdb.DuckDBPyConnection) -> pl.DataFrame:
    """One row per (measure, forecaster kind, world coupling), columns COLUMNS."""
    return run_figure_query(con, "figure_known_truth")


def known_truth_chart(points: pl.DataFrame) -> alt.FacetChart:
    """Lines with interval bars per measure (a panel each, own y scale), colour = forecaster kind."""
    require_columns(points, COLUMNS, "known_truth")
    contrasts = points.filter(pl.col("measure") != "mutual_information_bits")
    if contrasts.height == 0:
        raise ValueError(
            "known_truth: no known-truth intervals at the base setting; run `python -m analysis.known_truth`"
        )
    data = points.with_columns(
        pl.col("measure").replace_strict(MEASURES, default=pl.col("measure")).alias("panel")
    )
    kinds = [k for k in KIND_COLORS if k in set(data["forecaster_kind"])]
    color = alt.Color(
        "forecaster_kind:N",
        title="Forecaster",
        scale=alt.Scale(domain=kinds, range=[KIND_COLORS[k] for k in kinds]),
    )
    x = alt.X("world_coupling:Q", title="World coupling", scale=alt.Scale(domain=[0, 1]))
    base = alt.Chart().encode(x=x, color=color)
    lines = base.mark_line(point=True).encode(
        y=alt.Y("estimate:Q", title=None, scale=alt.Scale(zero=False)),
        tooltip=["forecaster_kind:N", "world_coupling:Q", alt.Tooltip("estimate:Q", format=".3f"),
                 alt.Tooltip("lo:Q", format=".3f"), alt.Tooltip("hi:Q", format=".3f")],
    )  # fmt: skip
    bars = base.mark_errorbar(ticks=True).encode(y="lo:Q", y2="hi:Q")
    zero = alt.Chart().mark_rule(color="#888", strokeDash=[4, 3]).encode(y=alt.datum(0))
    panels = [MEASURES[m] for m in MEASURES if m in set(data["measure"])]
    chart = (
        alt.layer(zero, bars, lines)
        .properties(width=260, height=220)
        .facet(data=data, column=alt.Column("panel:N", title=None, sort=panels))
        .resolve_scale(y="independent")
        .properties(
            title=alt.TitleParams(
                "Known truth: what the study finds against the dependence the world holds",
                subtitle=[
                    "base setting; crossed 95% intervals pooled over each group's runs; "
                    "negative regret difference favours the control"
                ],
            )
        )
    )
    return configure(chart)


def build_known_truth(con: duckdb.DuckDBPyConnection) -> tuple[alt.FacetChart, pl.DataFrame]:
    """Query and chart, for the figure pipeline."""
    points = query_known_truth(con)
    return known_truth_chart(points), points
