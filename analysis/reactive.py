"""Reactive outcomes beside the recorded ones: the regret contrast under traffic that answers the AV.

The recorded regret contrast scores both arms' offline selections against the one recorded future,
which reacted to what the AV really did; the reactive contrast scores the same selections against
traffic rolled out to answer each of them (`reactive_outcomes`, sql/README.md "Reactive outcomes").
The decisions are the same, so only the outcome column differs: the reactive contrast gets every
interval of the recorded one (fixed-run, crossed, stratified, seed-t; `analysis.estimands`) at the
reported settings, stored in `intervals` as estimand `reactive_regret_diff`.

Agreement: on the routes whose offline selections differ, how often the two contrasts have the same
strict sign (estimand `reactive_sign_agreement_rate`, a route-weighted ratio with crossed intervals),
and how the selections' recorded overlaps fare under reactive traffic: avoided (the selection
overlaps recorded but not its reactive traffic) or caused (the reverse). Only scenarios whose every
route has reactive outcomes count (`sql/queries/analysis_reactive_cells.sql`).

Run as `python -m analysis.reactive --db results.duckdb [--json]`.
"""

from __future__ import annotations

from dataclasses import dataclass

import duckdb
import numpy as np
import polars as pl

from analysis.data import Axes, _dense, query
from analysis.estimands import METHODS, Resamples, empty_rows, ratio_intervals
from records.arrays import NDArrayBool, NDArrayFloat

REACTIVE_ESTIMAND = "reactive_regret_diff"
AGREEMENT_ESTIMAND = "reactive_sign_agreement_rate"
AGREEMENT_METHODS = ("crossed",)
_MEASURES = (
    "reactive_regret_diff", "n_selection_changed", "n_sign_agree", "n_sign_disagree", "n_sign_tied",
    "n_sign_compared", "n_overlap_avoided", "n_overlap_caused", "n_reactive_overlap_avoided",
    "n_reactive_overlap_caused", "n_changed_recorded_overlaps", "n_changed_reactive_avoids",
    "n_changed_reactive_causes",
)  # fmt: skip
COUNT_COLUMNS = _MEASURES[1:]


@dataclass(frozen=True)
class ReactiveCells:
    """Reactive regret contrasts and agreement counts per (setting, run, scenario); arrays (T, R, J).

    The T axis is the study's (`Axes.setting_ids`); a cell without reactive outcomes is absent.
    """

    axes: Axes
    present: NDArrayBool
    measures: dict[str, NDArrayFloat]

    def __getitem__(self, name: str) -> NDArrayFloat:
        return self.measures[name]


def load_reactive_cells(con: duckdb.DuckDBPyConnection, axes: Axes) -> ReactiveCells:
    """The query's cells on the study's axes (`analysis.data.load_study_cells`)."""
    frame = query(con, "analysis_reactive_cells")
    present, arrays = _dense(frame, axes, _MEASURES)
    return ReactiveCells(axes, present, dict(zip(_MEASURES, arrays, strict=True)))


def reported_index(axes: Axes) -> np.ndarray:
    """Positions on the T axis of the `settings.reported` settings (the tables' settings)."""
    flags = axes.settings["reported"].fill_null(False).to_numpy()
    return np.flatnonzero(flags)


def reactive_rows(cells: ReactiveCells, resamples: Resamples) -> pl.DataFrame:
    """Every interval of the reactive regret contrast and the sign-agreement rate at the reported settings."""
    idx = reported_index(cells.axes)
    if idx.size == 0 or not cells.present[idx].any():
        return empty_rows()
    setting_ids = tuple(cells.axes.setting_ids[k] for k in idx)
    regret = ratio_intervals(
        REACTIVE_ESTIMAND, cells["reactive_regret_diff"][idx], cells.present[idx], setting_ids,
        cells.axes, resamples, methods=METHODS,
    )  # fmt: skip
    agreement = ratio_intervals(
        AGREEMENT_ESTIMAND, cells["n_sign_agree"][idx], cells["n_sign_compared"][idx], setting_ids,
        cells.axes, resamples, methods=AGREEMENT_METHODS, pooled=True,
    )  # fmt: skip
    return pl.concat([regret, agreement])


def agreement_table(cells: ReactiveCells, rows: pl.DataFrame, settings: pl.DataFrame) -> pl.DataFrame:
    """Per reported setting, pooled (train_size NULL) and per training size: agreement counts and rate."""
    axes = cells.axes
    groups: list[tuple[int | None, np.ndarray]] = [(None, np.arange(len(axes.run_ids)))]
    groups += [(size, axes.runs_of_size(size)) for size in axes.train_sizes]
    records = []
    for k in reported_index(axes):
        setting_id = axes.setting_ids[k]
        for size, runs in groups:
            sums = {c: float(cells[c][k, runs].sum()) for c in COUNT_COLUMNS}
            interval = rows.filter(
                (pl.col("estimand") == AGREEMENT_ESTIMAND)
                & (pl.col("setting_id") == setting_id)
                & (pl.col("method") == "crossed")
                & pl.col("run_id").is_null()
                & (pl.col("train_size").is_null() if size is None else pl.col("train_size") == size)
            )
            compared = sums["n_sign_compared"]
            records.append(
                {
                    "setting_id": setting_id,
                    "train_size": size,
                    "n_scenario_runs": int(cells.present[k, runs].sum()),
                    **{c: int(v) for c, v in sums.items()},
                    "sign_agreement_rate": sums["n_sign_agree"] / compared if compared else None,
                    "agreement_crossed_lo": interval["lo"][0] if interval.height else None,
                    "agreement_crossed_hi": interval["hi"][0] if interval.height else None,
                }
            )
    schema = {
        "setting_id": pl.String, "train_size": pl.Int32, "n_scenario_runs": pl.Int64,
        **{c: pl.Int64 for c in COUNT_COLUMNS},
        "sign_agreement_rate": pl.Float64,
        "agreement_crossed_lo": pl.Float64, "agreement_crossed_hi": pl.Float64,
    }  # fmt: skip
    table = pl.DataFrame(records, schema=schema)
    taus = settings.select("setting_id", "tau_m", "coupling_lambda")
    return taus.join(table, on="setting_id").sort(
        "tau_m", "train_size", descending=[True, False], nulls_last=False
    )


def main(argv: list[str] | None = None) -> None:
    """CLI: print the reactive regret intervals and the agreement rate at the reported settings."""
    from analysis.cli import run_cli
    from analysis.context import AnalysisContext
    from analysis.data import connect_read_only

    def compute(ctx: AnalysisContext) -> pl.DataFrame:
        con = connect_read_only(ctx.db_path)
        try:
            cells = load_reactive_cells(con, ctx.cells.axes)
        finally:
            con.close()
        return reactive_rows(cells, ctx.resamples)

    run_cli("Reactive regret and sign-agreement intervals at the reported settings.", compute, argv)


if __name__ == "__main__":
    main()
