"""The paper's tables from one warehouse, as frames, files and `intervals` rows.

`build_all_tables` reads the warehouse once (read-only), draws every bootstrap resample once from
the seed, computes every estimate and interval (bootstrap and the analytic cluster2,
`analysis.cluster`) and the crossed variance components (`analysis.variance`), writes them to
`intervals` and `variance_components` (replacing rows of the same keys) and, given an output
folder, each table as CSV (tidy numbers), Markdown and LaTeX (the paper-facing tables in the
paper's cell style, `analysis.paper_style`). The same warehouse and seed give identical numbers.

Run as `python -m analysis.tables --db results.duckdb --out DIR [--replicates N] [--seed S]`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import polars as pl

from analysis.bootstrap import DEFAULT_REPLICATES, DEFAULT_SEED
from analysis.clearance import clearance_table, load_reading_cells, reading_rows, stored_rows
from analysis.cluster import cluster2_rows
from analysis.concentration import concentration_rows, concentration_table
from analysis.data import connect_read_only, load_concentration_cells, load_study_cells, query
from analysis.description import study_description_table
from analysis.design import design_check
from analysis.effects import effect_rows
from analysis.estimands import draw_resamples
from analysis.funnel import funnel_table
from analysis.known_truth import known_truth_analysis, load_known_truth
from analysis.matching import matching_rows, path_table, select_matching_taus, selection_table
from analysis.paper_style import paper_cells
from analysis.qualitative import pick_decision_change, qualitative_table
from analysis.reactive import (
    REACTIVE_ESTIMAND,
    ReactiveCells,
    agreement_table,
    load_reactive_cells,
    reactive_rows,
)
from analysis.render import caption_with_note, write_table
from analysis.sanity import forecast_sanity_table
from analysis.store import write_intervals
from analysis.sweeps import SWEEP_FLAGS, sweep_table
from analysis.variance import components_from_rows, variance_display, variance_rows
from records.choices import data_source_note

CAPTIONS = {
    "aggregate": "Results at the two reported conditioning settings: route-weighted selection change, "
    "mean regret difference (control minus joint) with crossed, stratified, seed-t and two-way "
    "clustered (cluster2) 95% intervals.",
    "run_effects": "Run-level regret effects (control minus joint) with fixed-run scenario-bootstrap "
    "95% intervals.",
    "sensitivities": "Footprint, outcome-horizon, clearance-reading and temperature sensitivities: "
    "regret difference with seed-t and crossed 95% intervals (footprint, horizon and clearance rows at "
    "tau = 1; clearance: the recorded clearance term averaged over all steps or over the steps with a "
    "recorded actor only).",
    "lambda_tau": "Pairing-strength x temperature sweep: selection-change rate and regret difference, "
    "with the regret difference's cluster2 z-test p-value and its Holm adjustment over the grid's "
    "cells at each training size.",
    "matching_selection": "Per-run joint temperature matching the control's mean N_eff at tau = 1.",
    "matching_path": "Algebraic path at tau = 1 with crossed seed/scenario 95% intervals.",
    "forecast_sanity": "Forecast sanity check: six-seed means of scenario-averaged actor-level metrics.",
    "funnel": "Decision funnel per setting, pooled and per training size.",
    "concentration": "Candidate-conditioned concentration: mean N_eff, KL and TV "
    "(crossed means, run ranges).",
    "qualitative": "Candidate costs for one decision change "
    "(rule: tau = 1, no fallback, largest regret gap).",
    "variance_components": "Crossed seed x scenario variance components (REML) of the regret difference "
    "and the selection-change indicator per reported setting and training size: share of one cell's "
    "variance and of the pooled mean's variance at this study's seeds x scenarios.",
    "design_check": "Expected 95% half-widths at this study's design from the variance components "
    "(model: s2_seed/S + s2_scen/J + s2_res/SJ; bootstrap: the crossed bootstrap's expectation) "
    "beside the crossed bootstrap's actual half-width.",
    "study_description": "The paper's descriptive numbers beside this study's; counts compare as counts "
    "only where paper_sized (1,400 evaluation scenes, 300 support-development scenes, 12 runs).",
    "reactive_aggregate": "Reactive outcomes at the reported settings: the same offline selections scored "
    "against traffic that answers each of them; reactive regret difference (control minus joint) with "
    "crossed, stratified and seed-t 95% intervals, beside the recorded-trajectory regret difference.",
    "reactive_run_effects": "Run-level reactive regret effects (control minus joint) with fixed-run "
    "scenario-bootstrap 95% intervals.",
    "known_truth": "Known truth per world coupling and forecaster kind (and run) at the base setting: the "
    "oracle's AV-traffic mutual information and the scenes the coupling moves by > 1 m, the decision funnel, "
    "N_eff joint vs control, and the regret difference (control minus joint) with crossed, stratified and "
    "fixed-run 95% intervals.",
    "reactive_agreement": "Recorded vs reactive outcomes on the routes whose offline selections differ: "
    "routes whose recorded and reactive regret contrasts have the same sign (rate with crossed 95% "
    "interval), and the selections' recorded overlaps that reactive traffic avoids or causes.",
}


def reported_settings(settings: pl.DataFrame) -> list[tuple[float, str]]:
    """(tau_m, setting_id) of the `settings.reported` settings in the paper's order: larger tau first."""
    reported = settings.filter(pl.col("reported")).sort("tau_m", descending=True)
    return list(zip(reported["tau_m"].to_list(), reported["setting_id"].to_list(), strict=True))


def shown_settings(settings: pl.DataFrame) -> tuple[str, ...]:
    """Settings some table shows an analytic interval of: the reported ones and every sweep's."""
    flags = ["reported", *SWEEP_FLAGS.values()]
    shown = settings.filter(pl.any_horizontal(pl.col(f).fill_null(False) for f in flags))
    return tuple(shown["setting_id"].to_list())


def aggregate_table(
    rows: pl.DataFrame, settings: pl.DataFrame, estimand: str = "regret_diff"
) -> pl.DataFrame:
    """Reported tau x training size: selection change, regret delta (`estimand`) and its intervals."""
    frames = []
    for tau, setting_id in reported_settings(settings):
        sub = rows.filter(
            (pl.col("setting_id") == setting_id)
            & pl.col("run_id").is_null()
            & pl.col("train_size").is_not_null()
        )
        rate = sub.filter(
            (pl.col("estimand") == "selection_change_rate") & (pl.col("method") == "crossed")
        ).select("train_size", pl.col("estimate").alias("selection_change_rate"))
        regret = sub.filter(pl.col("estimand") == estimand).pivot(
            on="method", index="train_size", values=["estimate", "lo", "hi"]
        )
        for column in ("lo_cluster2", "hi_cluster2"):  # rows without the analytic intervals
            if column not in regret.columns:
                regret = regret.with_columns(pl.lit(None, dtype=pl.Float64).alias(column))
        frames.append(
            rate.join(regret, on="train_size").select(
                pl.lit(tau).alias("tau_m"),
                "train_size",
                "selection_change_rate",
                pl.col("estimate_crossed").alias("regret_diff"),
                pl.col("lo_crossed").alias("crossed_lo"),
                pl.col("hi_crossed").alias("crossed_hi"),
                pl.col("lo_stratified").alias("stratified_lo"),
                pl.col("hi_stratified").alias("stratified_hi"),
                pl.col("lo_seed_t").alias("seed_t_lo"),
                pl.col("hi_seed_t").alias("seed_t_hi"),
                pl.col("lo_cluster2").alias("cluster2_lo"),
                pl.col("hi_cluster2").alias("cluster2_hi"),
            )
        )
    return pl.concat(frames).sort("tau_m", "train_size", descending=[True, False])


def run_effects_table(
    rows: pl.DataFrame, run_order: tuple[str, ...], settings: pl.DataFrame, estimand: str = "regret_diff"
) -> pl.DataFrame:
    """Per run: fixed-run regret effect (`estimand`) and interval at each reported tau (tau = 4, then 1)."""
    out = pl.DataFrame({"run_id": list(run_order)})
    for tau, setting_id in reported_settings(settings):
        tag = f"tau{tau:g}"
        sub = rows.filter(
            (pl.col("estimand") == estimand)
            & (pl.col("method") == "fixed_run")
            & (pl.col("setting_id") == setting_id)
        ).select(
            "run_id",
            *([] if "train_size" in out.columns else ["train_size"]),
            pl.col("estimate").alias(f"{tag}_regret_diff"),
            pl.col("lo").alias(f"{tag}_lo"),
            pl.col("hi").alias(f"{tag}_hi"),
        )
        out = out.join(sub, on="run_id", how="left")
    return out


def sensitivities_table(
    settings: pl.DataFrame,
    rows: pl.DataFrame,
    clearance: pl.DataFrame | None = None,
    reported_reading: str | None = None,
) -> pl.DataFrame:
    """Footprint, horizon (and clearance-reading, `analysis.clearance`) and tau sweeps, with a `sweep` label.

    The sweeps' rows are under the reported clearance reading (`clearance_reading` column).
    """
    sweeps = [
        sweep_table(settings, rows, s).with_columns(
            pl.lit(s).alias("sweep"), pl.lit(reported_reading, dtype=pl.String).alias("clearance_reading")
        )
        for s in ("footprint", "horizon", "tau")
    ]
    if clearance is not None and clearance.height:
        sweeps.insert(2, clearance)
    return pl.concat(sweeps, how="diagonal").select("sweep", pl.exclude("sweep"))


def reactive_tables(
    effects: pl.DataFrame,
    reactive_intervals: pl.DataFrame,
    cells: ReactiveCells,
    run_order: tuple[str, ...],
    settings: pl.DataFrame,
) -> dict[str, pl.DataFrame]:
    """The reactive tables (`analysis.reactive`); none when the warehouse has no reactive outcomes."""
    if not reactive_intervals.filter(pl.col("estimand") == REACTIVE_ESTIMAND).height:
        return {}
    rows = pl.concat([effects.filter(pl.col("estimand") == "selection_change_rate"), reactive_intervals])
    recorded = aggregate_table(effects, settings).select(
        "tau_m", "train_size", pl.col("regret_diff").alias("recorded_regret_diff")
    )
    aggregate = (
        aggregate_table(rows, settings, REACTIVE_ESTIMAND)
        .drop("cluster2_lo", "cluster2_hi")
        .rename({"regret_diff": REACTIVE_ESTIMAND})
        .join(recorded, on=["tau_m", "train_size"], how="left")
    )
    return {
        "reactive_aggregate": aggregate,
        "reactive_run_effects": run_effects_table(reactive_intervals, run_order, settings, REACTIVE_ESTIMAND),
        "reactive_agreement": agreement_table(cells, reactive_intervals, settings),
    }


def build_all_tables(
    db_path: str | Path,
    out_dir: str | Path | None = None,
    replicates: int = DEFAULT_REPLICATES,
    seed: int = DEFAULT_SEED,
    *,
    store: bool = True,
) -> dict[str, pl.DataFrame]:
    """Every table of the paper (and 'intervals', all rows); written to out_dir and the warehouse."""
    con = connect_read_only(db_path)
    try:
        cells = load_study_cells(con)
        concentration = load_concentration_cells(con, cells.axes)
        sanity = forecast_sanity_table(con)
        qualitative = qualitative_table(pick_decision_change(con))
        description = study_description_table(con, concentration)
        readings = load_reading_cells(con, cells.axes)
        reactive = load_reactive_cells(con, cells.axes)
        known = load_known_truth(con, cells.axes)
        note = data_source_note(query(con, "data_sources")["data_source"].to_list())
    finally:
        con.close()
    resamples = draw_resamples(cells.axes, replicates, seed)
    analytic = cluster2_rows(cells, shown_settings(cells.axes.settings))
    effects = pl.concat([effect_rows(cells, resamples), analytic])
    variance = variance_rows(cells)
    conc_rows = concentration_rows(concentration, resamples)
    selection = select_matching_taus(concentration)
    match_rows = matching_rows(cells, selection, resamples)
    by_reading = reading_rows(readings, resamples)
    reactive_intervals = reactive_rows(reactive, resamples)
    known_truth, known_rows = known_truth_analysis(known, cells, concentration, replicates, seed)
    intervals = pl.concat(
        [effects, conc_rows, match_rows, stored_rows(readings, by_reading), reactive_intervals]
        + ([known_rows] if known_rows.height else [])
    )
    settings = cells.axes.settings
    tables = {
        "aggregate": aggregate_table(effects, settings),
        "run_effects": run_effects_table(effects, cells.axes.run_ids, settings),
        "sensitivities": sensitivities_table(
            settings, effects, clearance_table(readings, by_reading, settings), readings.reported
        ),
        "lambda_tau": sweep_table(settings, effects, "lambda_tau"),
        "matching_selection": selection_table(cells.axes, selection),
        "matching_path": path_table(match_rows),
        "forecast_sanity": sanity,
        "funnel": funnel_table(cells, effects),
        "concentration": concentration_table(concentration, conc_rows),
        "qualitative": qualitative,
        "study_description": description,
        "variance_components": variance,
        "design_check": design_check(components_from_rows(variance), effects),
        **reactive_tables(effects, reactive_intervals, reactive, cells.axes.run_ids, settings),
        **({"known_truth": known_truth} if known_truth.height else {}),
    }
    if out_dir is not None:
        displays = {**paper_cells(settings), "variance_components": variance_display}
        for name, frame in tables.items():
            display = displays[name](frame) if name in displays else None
            write_table(frame, Path(out_dir), name, caption_with_note(CAPTIONS[name], note), display)
    if store:
        write_intervals(db_path, intervals, variance)
    return {**tables, "intervals": intervals}


def main(argv: list[str] | None = None) -> None:
    """CLI: build every table."""
    p = argparse.ArgumentParser(description="Build the paper's tables from a warehouse.")
    p.add_argument("--db", required=True)
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--replicates", type=int, default=DEFAULT_REPLICATES)
    p.add_argument("--seed", type=int, default=DEFAULT_SEED)
    args = p.parse_args(argv)
    tables = build_all_tables(args.db, args.out, args.replicates, args.seed)
    print(f"wrote {len(tables) - 1} tables to {args.out} and {tables['intervals'].height} interval rows")


if __name__ == "__main__":
    main()
