"""The two headline contrasts at every setting: regret difference and offline selection-change rate.

regret_diff is control minus joint recorded-trajectory regret, routes averaged within a scenario and
then scenarios averaged (negative favours the control). selection_change_rate is route-weighted:
changed offline selections over routes.

Run as `python -m analysis.effects --db results.duckdb [--json] [--replicates N]`.
"""

from __future__ import annotations

import polars as pl

from analysis.data import StudyCells
from analysis.estimands import METHODS, Resamples, ratio_intervals


def regret_diff_rows(cells: StudyCells, resamples: Resamples) -> pl.DataFrame:
    """'regret_diff' with fixed-run, crossed, stratified and seed-t intervals at every setting."""
    return ratio_intervals(
        "regret_diff", cells.regret_diff, cells.present, cells.axes.setting_ids, cells.axes, resamples,
        methods=METHODS,
    )  # fmt: skip


def selection_change_rows(cells: StudyCells, resamples: Resamples) -> pl.DataFrame:
    """'selection_change_rate' per run, per size and pooled (sizes held fixed) at every setting."""
    return ratio_intervals(
        "selection_change_rate", cells.n_selection_changed, cells.n_routes, cells.axes.setting_ids,
        cells.axes, resamples, methods=METHODS, pooled=True,
    )  # fmt: skip


def effect_rows(cells: StudyCells, resamples: Resamples) -> pl.DataFrame:
    """Both contrasts, stacked."""
    return pl.concat([regret_diff_rows(cells, resamples), selection_change_rows(cells, resamples)])


def main(argv: list[str] | None = None) -> None:
    """CLI: print the effect intervals of every setting."""
    from analysis.cli import run_cli

    run_cli(
        "Regret and selection-change intervals at every setting.",
        lambda ctx: effect_rows(ctx.cells, ctx.resamples),
        argv,
    )


if __name__ == "__main__":
    main()
