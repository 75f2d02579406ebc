"""The temperature sweep of the regret contrast and of mean N_eff for both arms (log tau).

No figure of the paper: the paper reports the sweep as the temperature rows of its Table IV.

Left: mean run-level regret difference (control minus joint) per training size, with seed-t (or
crossed) intervals where `intervals` holds them. Right: the candidate-conditioned effective number of
traffic modes of the learned joint and the product control, which flattens as tau grows.
"""

from __future__ import annotations

from dataclasses import dataclass

import altair as alt
import duckdb
import polars as pl

from figures.query import REGRET_ESTIMAND, query_intervals, require_columns, run_figure_query
from figures.style import ARM_LABELS, arm_color_scale, configure, train_size_label

REGRET_COLUMNS = ("train_size", "tau_m", "setting_id", "regret_diff")
NEFF_COLUMNS = ("train_size", "tau_m", "arm", "neff")
PANEL_WIDTH_PX = 330
PANEL_HEIGHT_PX = 250


@dataclass(frozen=True)
class TemperatureSweep:
    """The two frames of the figure; `regret` carries lo/hi/method (null without intervals)."""

    regret: pl.DataFrame  # one row per (train_size, tau_m)
    neff: pl.DataFrame  # one row per (train_size, tau_m, arm)


def query_temperature_sweep(con: duckdb.DuckDBPyConnection) -> TemperatureSweep:
    """Regret contrast and N_eff per training size and tau against the product control."""
    regret = run_figure_query(con, "figure_temperature_regret")
    intervals = query_intervals(con, "figure_temperature_intervals", {"estimand": REGRET_ESTIMAND})
    if intervals is None or intervals.height == 0:
        regret = regret.with_columns(
            pl.lit(None, pl.Float64).alias("lo"),
            pl.lit(None, pl.Float64).alias("hi"),
            pl.lit(None, pl.String).alias("method"),
        )
    else:
        regret = regret.join(intervals, on=["setting_id", "train_size"], how="left")
    neff = run_figure_query(con, "figure_temperature_neff")
    return TemperatureSweep(regret=regret, neff=neff)


METHOD_LABELS = {"seed_t": "seed-t", "crossed": "crossed"}
DODGE_FACTOR = 1.05  # training sizes drawn slightly apart on the log axis so their bars do not overlap


def _tick_taus(frame: pl.DataFrame) -> list[float]:
    """Axis labels: the smallest tau and the grid's taus (`on_grid`); the dense matching taus get none."""
    taus = frame["tau_m"].to_list()
    on_grid = frame["on_grid"].to_list() if "on_grid" in frame.columns else [True] * len(taus)
    return sorted({min(taus), *(t for t, grid in zip(taus, on_grid, strict=True) if grid)})


def _log_tau_axis(frame: pl.DataFrame, field: str = "tau_m") -> alt.X:
    taus = frame["tau_m"].to_list()
    lo, hi = min(taus), max(taus)
    return alt.X(
        f"{field}:Q",
        title="conditioning temperature τ (m, log scale)",
        scale=alt.Scale(type="log", domain=[lo / 1.25, hi * 1.25], nice=False),
        axis=alt.Axis(values=_tick_taus(frame), format="g", labelOverlap="greedy"),
    )


def regret_panel(regret: pl.DataFrame) -> alt.LayerChart:
    """Mean regret difference vs log tau, one line per training size, interval bars if present."""
    require_columns(regret, REGRET_COLUMNS, "temperature sweep (regret)")
    sizes = sorted(set(regret["train_size"].to_list()))
    dodge = {size: DODGE_FACTOR ** (k - (len(sizes) - 1) / 2) for k, size in enumerate(sizes)}
    data = regret.with_columns(
        pl.col("train_size").map_elements(train_size_label, return_dtype=pl.String).alias("training"),
        (pl.col("tau_m") * pl.col("train_size").replace_strict(dodge, return_dtype=pl.Float64)).alias(
            "tau_shown"
        ),
    )
    if "lo" not in data.columns:
        data = data.with_columns(pl.lit(None, pl.Float64).alias("lo"), pl.lit(None, pl.Float64).alias("hi"))
    has_intervals = data["lo"].is_not_null().any()
    base = alt.Chart(data).encode(
        x=_log_tau_axis(data, "tau_shown"),
        color=alt.Color("training:N", title="training set"),
    )
    y = alt.Y("regret_diff:Q", title="regret difference (control − joint)")
    layers = [alt.Chart(data).mark_rule(color="#666666", strokeDash=[4, 3]).encode(y=alt.datum(0))]
    if has_intervals:
        layers.append(
            base.mark_rule(strokeWidth=1.5, opacity=0.7)
            .encode(y="lo:Q", y2="hi:Q")
            .transform_filter("isValid(datum.lo) && isValid(datum.hi)")
        )
    layers += [
        base.mark_line(strokeWidth=2).encode(y=y),
        base.mark_point(filled=True, size=45).encode(
            y=y, tooltip=["training:N", "tau_m:Q", alt.Tooltip("regret_diff:Q", format=".3f"), "lo:Q", "hi:Q"]
        ),
    ]
    methods = (
        sorted({METHOD_LABELS.get(m, m) for m in data["method"].drop_nulls().to_list()})
        if ("method" in data.columns)
        else []
    )
    note = f"bars: {' / '.join(methods)} 95% intervals" if has_intervals else "no intervals in the warehouse"
    # LayerChart, not alt.layer: no layer has a facet channel, and alt.layer is typed as maybe a FacetChart
    return alt.LayerChart(layer=layers).properties(
        width=PANEL_WIDTH_PX,
        height=PANEL_HEIGHT_PX,
        title=alt.TitleParams("Regret contrast", subtitle=[note]),
    )


def neff_panel(neff: pl.DataFrame) -> alt.LayerChart:
    """Mean N_eff vs log tau: colour = arm, dash = training size."""
    require_columns(neff, NEFF_COLUMNS, "temperature sweep (N_eff)")
    data = neff.with_columns(
        pl.col("arm").replace_strict(ARM_LABELS, return_dtype=pl.String).alias("forecast"),
        pl.col("train_size").map_elements(train_size_label, return_dtype=pl.String).alias("training"),
    )
    base = alt.Chart(data).encode(
        x=_log_tau_axis(data),
        y=alt.Y("neff:Q", title="mean effective traffic modes N_eff", scale=alt.Scale(domain=[1, 6])),
        color=alt.Color("forecast:N", title="forecast", scale=arm_color_scale()),
    )
    # dash only on the lines, so the training-set legend shows dashes rather than dots
    lines = base.mark_line(strokeWidth=2).encode(
        strokeDash=alt.StrokeDash("training:N", title="training set")
    )
    points = base.mark_point(filled=True, size=35).encode(
        detail="training:N",
        tooltip=["forecast:N", "training:N", "tau_m:Q", alt.Tooltip("neff:Q", format=".2f")],
    )
    return alt.LayerChart(layer=[lines, points]).properties(
        width=PANEL_WIDTH_PX,
        height=PANEL_HEIGHT_PX,
        title=alt.TitleParams(
            "Candidate-conditioned concentration", subtitle=["N_eff = exp(entropy of w_m(c))"]
        ),
    )


def temperature_sweep_chart(sweep: TemperatureSweep) -> alt.HConcatChart:
    """The two panels side by side, colour scales independent."""
    if sweep.regret.height == 0 and sweep.neff.height == 0:
        raise ValueError("temperature sweep: no product-control settings in run_effects or run_concentration")
    reported = (
        sorted(set(sweep.regret.filter(pl.col("reported"))["tau_m"].to_list()))
        if "reported" in sweep.regret.columns
        else []
    )
    shown = " and ".join(f"τ = {t:g} m" for t in reported)
    subtitle = f"{shown} {'is' if len(reported) == 1 else 'are'} reported; the others are exploratory"
    chart = (
        alt.hconcat(regret_panel(sweep.regret), neff_panel(sweep.neff))
        .resolve_scale(color="independent", strokeDash="independent")
        .properties(
            title=alt.TitleParams(
                "Temperature sweep against the product control (base footprint, full outcome horizon)",
                subtitle=[subtitle if reported else "the temperatures are exploratory"],
            )
        )
    )
    return configure(chart)


def build_temperature_sweep(con: duckdb.DuckDBPyConnection) -> tuple[alt.HConcatChart, TemperatureSweep]:
    """Query and chart, for the figure pipeline."""
    sweep = query_temperature_sweep(con)
    return temperature_sweep_chart(sweep), sweep
