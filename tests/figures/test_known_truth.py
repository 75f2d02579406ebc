"""Known-truth figure: one point per (measure, world coupling, forecaster kind), from the stored intervals."""

from __future__ import annotations

import duckdb
import polars as pl
import pytest

from figures.known_truth import COLUMNS, known_truth_chart, query_known_truth
from figures.query import open_warehouse


@pytest.fixture(scope="module")
def points(intervals_db) -> pl.DataFrame:
    with open_warehouse(intervals_db) as con:
        return query_known_truth(con)


def test_points_are_the_stored_crossed_intervals(points, intervals_db) -> None:
    assert set(points["measure"]) == {"regret_diff", "selection_change_rate"}  # no oracle run: no MI
    assert points.select("measure", "world_coupling", "forecaster_kind").is_duplicated().sum() == 0
    con = duckdb.connect(str(intervals_db), read_only=True)
    try:
        stored = con.sql(
            "select estimate, lo, hi from intervals join settings using (setting_id) where is_base "
            "and estimand = 'known_truth.regret_diff@0/learned' and method = 'crossed' "
            "and run_id is null and train_size is null"
        ).fetchall()
    finally:
        con.close()
    at0 = points.filter((pl.col("measure") == "regret_diff") & (pl.col("world_coupling") == 0.0))
    assert [tuple(r) for r in at0.select("estimate", "lo", "hi").rows()] == stored
    assert ((points["lo"] <= points["estimate"]) & (points["estimate"] <= points["hi"])).all()


def test_chart_has_a_panel_per_measure_and_a_line_per_kind(points) -> None:
    spec = known_truth_chart(points).to_dict()
    rows = next(iter(spec["datasets"].values()))
    assert len(rows) == points.height == 4  # 2 measures x 2 couplings, learned only
    assert spec["facet"]["column"]["field"] == "panel"
    assert spec["resolve"]["scale"]["y"] == "independent"


def test_without_known_truth_rows_the_figure_is_refused(points) -> None:
    with pytest.raises(ValueError, match="analysis.known_truth"):
        known_truth_chart(points.filter(pl.col("measure") == "mutual_information_bits"))
    with pytest.raises(ValueError, match="lacks columns"):
        known_truth_chart(points.drop("lo"))
    assert set(COLUMNS) <= set(points.columns)
