"""Coupling cells of figure 1: 6 non-zero cells at lambda = 0, 26 at lambda = 1, marginals kept (Eq. 2)."""

from __future__ import annotations

import polars as pl
import pytest

from figures.pairing_comparison import pairing_comparison_chart, query_pairing_comparison
from figures.query import open_warehouse


@pytest.fixture(scope="module", params=["synthetic_db", "handmade_db"])
def cells(request) -> pl.DataFrame:
    with open_warehouse(request.getfixturevalue(request.param)) as con:
        frame, _, _ = query_pairing_comparison(con)
    return frame


def test_nonzero_cells_are_6_for_joint_and_26_for_control(cells: pl.DataFrame) -> None:
    nonzero = cells.filter(pl.col("coupling") > 0).group_by("coupling_lambda").len().sort("coupling_lambda")
    assert nonzero["len"].to_list() == [6, 26]
    assert cells.height == 2 * 36


def test_coupling_keeps_both_marginals(cells: pl.DataFrame) -> None:
    for lam in (0.0, 1.0):
        one = cells.filter(pl.col("coupling_lambda") == lam)
        av = one.group_by("av_mode").agg(pl.col("coupling").sum()).sort("av_mode")["coupling"].to_numpy()
        traffic = (
            one.group_by("traffic_scene").agg(pl.col("coupling").sum()).sort("traffic_scene")["coupling"]
        )
        assert av == pytest.approx(traffic.to_numpy(), abs=1e-12)
        assert av.sum() == pytest.approx(1.0, abs=1e-9)


def test_learned_pairing_is_the_diagonal(cells: pl.DataFrame) -> None:
    joint = cells.filter((pl.col("coupling_lambda") == 0.0) & (pl.col("coupling") > 0))
    assert (joint["av_mode"] == joint["traffic_scene"]).all()


def test_chart_requires_its_columns() -> None:
    with pytest.raises(ValueError, match="lacks columns"):
        pairing_comparison_chart(pl.DataFrame({"coupling": [0.5]}))


def test_unknown_scenario_raises(synthetic_db) -> None:
    with open_warehouse(synthetic_db) as con, pytest.raises(ValueError, match="no mode_probs"):
        query_pairing_comparison(con, "no-run", "no-scenario")


@pytest.mark.parametrize(("fixed_mode", "n_control_cells"), [(2, 26), (None, 36)])
def test_cells_follow_the_runs_fixed_pair(handmade_db, tmp_path, fixed_mode, n_control_cells) -> None:
    """An external run's fixed pair (run_controls) is the one kept; with none, all six recombine."""
    import shutil

    import duckdb

    db = tmp_path / "fixed.duckdb"
    shutil.copy(handmade_db, db)
    con = duckdb.connect(str(db))
    run_id, scenario_id = con.execute("select run_id, scenario_id from mode_probs limit 1").fetchall()[0]
    con.execute("insert into run_controls values (?, ?)", [run_id, fixed_mode])
    con.close()
    with open_warehouse(db) as con:
        cells, _, _ = query_pairing_comparison(con, run_id, scenario_id)
    control = cells.filter((pl.col("coupling_lambda") == 1.0) & (pl.col("coupling") > 0))
    assert control.height == n_control_cells
    if fixed_mode is not None:
        fixed = control.filter((pl.col("av_mode") == fixed_mode) | (pl.col("traffic_scene") == fixed_mode))
        assert fixed.height == 1 and fixed["av_mode"][0] == fixed["traffic_scene"][0] == fixed_mode
    av = control.group_by("av_mode").agg(pl.col("coupling").sum()).sort("av_mode")["coupling"].to_numpy()
    assert av.sum() == pytest.approx(1.0, abs=1e-9)
