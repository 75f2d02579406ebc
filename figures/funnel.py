"""Fig. 3 of the paper: the decision funnel at the reported settings (tau = 1 m and 4 m), pooled over runs.

From every route/run evaluation down to offline selection changes, the bars show where the product
control and the learned joint forecast begin to disagree (paper, Sec. V-B).
"""

from __future__ import annotations

import altair as alt
import duckdb
import polars as pl

from figures.query import column_range, require_columns, run_figure_query
from figures.style import configure, tau_label

COLUMNS = ("tau_m", "stage_index", "stage", "n", "n_routes", "fraction")
N_STAGES = 5


def query_funnel(con: duckdb.DuckDBPyConnection) -> pl.DataFrame:
    """Five funnel rows per reported setting (columns COLUMNS + n_runs), from route_contrasts."""
    return run_figure_query(con, "figure_funnel")


def funnel_chart(stages: pl.DataFrame) -> alt.FacetChart:
    """Horizontal bars of counts per stage, labelled 'count (percent)', one row of panels per tau.

    stages: one row per (tau_m, stage), columns COLUMNS.
    """
    require_columns(stages, COLUMNS, "funnel")
    if stages.height == 0:
        raise ValueError("funnel: no route_contrasts rows at the reported settings")
    data = stages.with_columns(
        pl.col("tau_m").map_elements(tau_label, return_dtype=pl.String).alias("panel"),
        pl.format("{} ({}%)", pl.col("n"), (100 * pl.col("fraction")).round(1)).alias("label"),
    )
    max_n = column_range(data, "n", "funnel")[1]
    order = data.sort("stage_index")["stage"].unique(maintain_order=True).to_list()
    base = alt.Chart().encode(
        y=alt.Y("stage:N", sort=order, title=None, axis=alt.Axis(labelLimit=260)),
        # head room on the right for the 'count (percent)' labels
        x=alt.X("n:Q", title="route/run evaluations", scale=alt.Scale(domain=[0, 1.3 * max_n], nice=False)),
    )
    bars = base.mark_bar(color="#4c78a8").encode(
        opacity=alt.condition("datum.stage_index == 5", alt.value(1.0), alt.value(0.7)),
        tooltip=["stage:N", "n:Q", alt.Tooltip("fraction:Q", format=".1%")],
    )
    text = base.mark_text(align="left", dx=4, fontSize=12).encode(text="label:N")
    panels = [tau_label(t) for t in sorted(set(data["tau_m"]))]
    n_runs = int(column_range(data, "n_runs", "funnel")[1]) if "n_runs" in data.columns else None
    pooled = f"pooled over {n_runs} runs" if n_runs else "pooled over runs"
    chart = (
        alt.layer(bars, text)
        .properties(width=420, height=170)
        .facet(data=data, row=alt.Row("panel:N", title=None, sort=panels))
        .properties(
            title=alt.TitleParams(
                "Decision funnel: product control vs learned joint",
                subtitle=[f"λ = 1, unit footprint, 6 s outcomes; {pooled}; percent of routes evaluated"],
            )
        )
    )
    return configure(chart)


def build_funnel(con: duckdb.DuckDBPyConnection) -> tuple[alt.FacetChart, pl.DataFrame]:
    """Query and chart, for the figure pipeline."""
    stages = query_funnel(con)
    return funnel_chart(stages), stages
