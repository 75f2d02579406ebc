"""The paper's descriptive numbers beside this study's: the `study_description` table.

The warehouse view `study_description` (`sql/views/study_description.sql`) holds one row per
quantity the paper states about its data and runs (candidates per scene, traffic future
availability, scenes with complete traffic futures, scenes with an observed actor within 20 m,
support thresholds, fallback removals, the control's N_eff floor over the matching grid), the
paper's value beside it and `paper_sized`, which says whether the study has the paper's size, so
whether a count compares as a count. This module reads it and adds the two cells a reader compares
(`this_study`, `paper`) as text in the paper's style: "15 of 1,400", "72.6%", "8.47–11.24".

A count on a smaller study compares only as a share of its `n`; a mean, share or range compares only
when the data are AV2 validation scenes selected as the paper's (the synthetic world is not:
`data_source` says where the runs' scenes came from); the `definition` column says what each number
is. The N_eff row needs the concentration views, the costly part of the analysis: `analysis.tables`
passes the concentration cells it already loaded, so the row costs nothing extra there.

Run as `python -m analysis.description --db results.duckdb [--json]`.
"""

from __future__ import annotations

from collections.abc import Callable

import duckdb
import numpy as np
import polars as pl

from analysis.data import ConcentrationCells, query

EN_DASH = "\u2013"
NEFF_FLOOR = "control_neff_matching_min"  # the one quantity that needs the concentration views
COLUMNS = (
    "quantity", "this_study", "paper", "paper_sized", "data_source", "value", "lo", "hi", "n", "unit",
    "paper_value", "paper_lo", "paper_hi", "paper_n", "definition",
)  # fmt: skip


def _number(value: float, decimals: int = 2) -> str:
    """Integers without decimals (with thousands separators), others with `decimals`."""
    if float(value).is_integer():
        return f"{int(value):,}"
    return f"{value:,.{decimals}f}"


def _mean_max(value: float | None, lo: float | None, hi: float | None, n: int | None) -> str:
    if value is None:
        return ""
    return _number(value) + ("" if hi is None else f" (max {_number(hi)})")


def _share(value: float | None, lo: float | None, hi: float | None, n: int | None) -> str:
    return "" if value is None else f"{100.0 * value:.1f}%"


def _count(value: float | None, lo: float | None, hi: float | None, n: int | None) -> str:
    if value is None or n is None:
        return "not recorded"
    return f"{_number(value)} of {n:,}"


def _range(value: float | None, lo: float | None, hi: float | None, n: int | None) -> str:
    if lo is None or hi is None:
        return ""
    return f"{lo:.2f}{EN_DASH}{hi:.2f}"


# How a quantity's cells read, by its unit (the view's `unit` column).
STYLES: dict[str, Callable[[float | None, float | None, float | None, int | None], str]] = {
    "candidates": _mean_max,
    "share": _share,
    "scenarios": _count,
    "route/run selection changes": _count,
    "m": _range,
    "modes": _range,
}


def _cell(unit: str, value: float | None, lo: float | None, hi: float | None, n: int | None) -> str:
    style = STYLES.get(unit)
    if style is None:
        return "" if value is None else _number(value)
    return style(value, lo, hi, n)


def neff_floor_row(
    con: duckdb.DuckDBPyConnection, concentration: ConcentrationCells, like: pl.DataFrame
) -> pl.DataFrame:
    """The `NEFF_FLOOR` row from concentration cells already loaded, as the view computes it.

    Per run: the mean of `neff_control` over the run's scenarios at each `in_matching` setting, then
    the smallest over those settings; the row holds their mean, min and max over runs. The paper's
    columns come from `paper_description`, `paper_sized` and `data_source` from the other rows.
    """
    settings = concentration.axes.settings
    matching = np.flatnonzero(settings["in_matching"].fill_null(False).to_numpy())
    present = concentration.present[matching]  # (T', R, J)
    n_scenarios = present.sum(axis=2)
    with np.errstate(invalid="ignore", divide="ignore"):
        run_means = (concentration.neff_control[matching] * present).sum(axis=2) / n_scenarios
    run_means = np.where(n_scenarios > 0, run_means, np.inf)
    floors = run_means.min(axis=0) if matching.size else np.zeros(0)
    floors = floors[np.isfinite(floors)]
    found = floors.size > 0
    paper = query(con, "analysis_paper_description", {"quantity": NEFF_FLOOR})
    return paper.select(
        "position",
        "quantity",
        pl.lit(float(floors.mean()) if found else None, pl.Float64).alias("value"),
        pl.lit(float(floors.min()) if found else None, pl.Float64).alias("lo"),
        pl.lit(float(floors.max()) if found else None, pl.Float64).alias("hi"),
        pl.lit(int(floors.size), pl.Int64).alias("n"),
        "unit",
        "paper_value",
        "paper_lo",
        "paper_hi",
        "paper_n",
        pl.lit(like["paper_sized"][0], pl.Boolean).alias("paper_sized"),
        pl.lit(like["data_source"][0], pl.String).alias("data_source"),
        "definition",
    )


def study_description_table(
    con: duckdb.DuckDBPyConnection, concentration: ConcentrationCells | None = None
) -> pl.DataFrame:
    """The view's rows in order, with the `this_study` and `paper` text cells.

    Given the concentration cells the analysis already loaded, the N_eff row is computed from them
    (`neff_floor_row`) instead of by the view, whose concentration views are the costly part.
    """
    computed = None if concentration is None else NEFF_FLOOR
    rows = query(con, "analysis_study_description", {"computed": computed})
    if rows.height == 0:
        raise ValueError("the study_description view has no rows")
    if concentration is not None:
        extra = neff_floor_row(con, concentration, rows)
        rows = pl.concat([rows, extra.cast(rows.schema)]).sort("position")
    this_study = [_cell(r["unit"], r["value"], r["lo"], r["hi"], r["n"]) for r in rows.iter_rows(named=True)]
    paper = [
        _cell(r["unit"], r["paper_value"], r["paper_lo"], r["paper_hi"], r["paper_n"])
        for r in rows.iter_rows(named=True)
    ]
    return rows.with_columns(
        pl.Series("this_study", this_study, dtype=pl.String), pl.Series("paper", paper, dtype=pl.String)
    ).select(COLUMNS)


def main(argv: list[str] | None = None) -> None:
    """CLI: print the study description."""
    from analysis.cli import run_query_cli
    from analysis.data import load_concentration_cells, load_study_cells

    def compute(con: duckdb.DuckDBPyConnection) -> pl.DataFrame:
        # The N_eff row from the stored concentration cells (marts), not from the views behind it.
        return study_description_table(con, load_concentration_cells(con, load_study_cells(con).axes))

    run_query_cli("The paper's descriptive numbers beside this study's.", compute, argv)


if __name__ == "__main__":
    main()
