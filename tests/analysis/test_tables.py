"""End to end on a small test warehouse: tables, intervals write-back, rebuild identity."""

from __future__ import annotations

import shutil

import duckdb
import numpy as np
import polars as pl
import pytest

from analysis.data import connect_read_only, load_concentration_cells, load_study_cells, query
from analysis.matching import select_matching_taus
from analysis.tables import build_all_tables
from tests.oracles.effects import route_effects
from warehouse.marts import refresh_runs


@pytest.fixture(scope="module")
def built(tiny_warehouse, tmp_path_factory):
    out = tmp_path_factory.mktemp("tables")
    return tiny_warehouse, out, build_all_tables(tiny_warehouse, out, replicates=200)


def test_every_table_is_written_in_three_formats(built):
    _, out, tables = built
    for name in tables:
        if name == "intervals":
            continue
        for ext in ("csv", "md", "tex"):
            assert (out / f"{name}.{ext}").is_file(), f"{name}.{ext} missing"
    assert r"\toprule" in (out / "aggregate.tex").read_text()
    assert tables["aggregate"].height == 4  # two taus x two training sizes


def test_rebuild_gives_identical_numbers_and_one_row_per_key(built, tmp_path):
    db, _, first = built
    second = build_all_tables(db, tmp_path, replicates=200)
    for name, frame in first.items():
        other = second[name]
        assert frame.columns == other.columns and frame.height == other.height, name
        for column in frame.columns:
            a, b = frame[column], other[column]
            if a.dtype.is_float():  # SQL averages may differ in the last bits under parallel execution
                np.testing.assert_allclose(
                    a.to_numpy(), b.to_numpy(), rtol=0, atol=1e-12, err_msg=f"{name}.{column}"
                )
            else:
                assert a.equals(b), f"{name}.{column} changed on rebuild"
    con = duckdb.connect(str(db), read_only=True)
    try:
        n_rows = con.sql("select count(*) from intervals").fetchall()[0][0]
        n_keys = con.sql(
            "select count(*) from"
            " (select distinct estimand, setting_id, train_size, run_id, method from intervals)"
        ).fetchall()[0][0]
    finally:
        con.close()
    assert n_rows == n_keys == first["intervals"].height


def test_cells_agree_with_the_scenario_effects_view_and_funnel_identity_holds(tiny_warehouse, built):
    con = connect_read_only(tiny_warehouse)
    try:
        cells = load_study_cells(con)
        view = con.sql("select setting_id, run_id, scenario_id, regret_diff from scenario_effects").pl()
    finally:
        con.close()
    ax = cells.axes
    t = [ax.setting_index(s) for s in view["setting_id"]]
    r = [ax.run_ids.index(x) for x in view["run_id"]]
    j = [ax.scenario_ids.index(x) for x in view["scenario_id"]]
    np.testing.assert_allclose(cells.regret_diff[t, r, j], view["regret_diff"].to_numpy(), atol=1e-12)
    funnel = built[2]["funnel"]
    assert (
        funnel["n_preselection_changed"] - funnel["n_fallback_removed"] == funnel["n_selection_changed"]
    ).all()


def test_matching_selection_ignores_recorded_outcomes(tiny_warehouse, tmp_path):
    copy = tmp_path / "perturbed.duckdb"
    shutil.copy(tiny_warehouse, copy)
    con = duckdb.connect(str(copy))
    con.execute(
        "update recorded_outcomes set regret = regret * 3 + 1, cost = cost + 5, overlap = not overlap"
    )
    refresh_runs(con)  # facts changed outside warehouse.writers: the marts re-derived from them
    con.close()
    selections = []
    for path in (tiny_warehouse, copy):
        con = connect_read_only(path)
        try:
            cells = load_study_cells(con)
            selections.append((select_matching_taus(load_concentration_cells(con, cells.axes)), cells))
        finally:
            con.close()
    (a, cells_a), (b, cells_b) = selections
    np.testing.assert_array_equal(a.selected_tau_m, b.selected_tau_m)
    assert not np.allclose(cells_a.regret_joint, cells_b.regret_joint)  # the perturbation took effect


def test_qualitative_costs_match_the_planner_selection_costs(tiny_warehouse, built):
    con = connect_read_only(tiny_warehouse)
    try:
        routes = route_effects(con)
    finally:
        con.close()
    changes = routes.filter(
        (pl.col("setting_id") == "tau1-lam1-fp1-h6") & pl.col("selection_changed") & ~pl.col("fallback")
    )
    assert changes.height > 0  # so the table below cannot be empty
    table = built[2]["qualitative"]
    assert table.height == 2
    rule = changes.with_columns(pl.col("regret_diff").abs().alias("gap")).sort(
        ["gap", "run_id", "scenario_id", "route_id"], descending=[True, False, False, False]
    )
    assert table.select("run_id", "scenario_id", "route_id").row(0) == rule.select(
        "run_id", "scenario_id", "route_id"
    ).row(0)
    assert table["selected_joint"].sum() == 1 and table["selected_control"].sum() == 1
    row = table.row(0, named=True)
    con = connect_read_only(tiny_warehouse)
    try:
        decided = con.sql(
            "select arm, selected_candidate_id, selected_cost from route_decisions "
            "where run_id = $r and scenario_id = $s and route_id = $q and setting_id = 'tau1-lam1-fp1-h6'",
            params={"r": row["run_id"], "s": row["scenario_id"], "q": row["route_id"]},
        ).pl()
    finally:
        con.close()
    for arm in ("joint", "control"):
        chosen = table.filter(pl.col(f"selected_{arm}"))
        stored = decided.filter(pl.col("arm") == arm)
        assert chosen["candidate_id"][0] == stored["selected_candidate_id"][0]
        assert chosen[f"cost_{arm}"][0] == pytest.approx(stored["selected_cost"][0], abs=1e-9)


def test_forecast_sanity_has_one_row_per_size_and_forecast(built):
    sanity = built[2]["forecast_sanity"]
    assert sanity.select("train_size", "forecast").rows() == [
        (1000, "joint"),
        (1000, "marginal"),
        (5000, "joint"),
        (5000, "marginal"),
    ]
    assert (sanity["n_runs"] == 2).all()


def test_query_helper_binds_parameters(tiny_warehouse):
    con = connect_read_only(tiny_warehouse)
    try:
        pick = query(con, "analysis_qualitative_pick", {"setting_id": "no-such-setting"})
    finally:
        con.close()
    assert pick.height == 0


def test_paper_tables_show_paper_cells_while_the_csv_stays_numeric(built):
    _, out, tables = built
    md = (out / "aggregate.md").read_text(encoding="utf-8")
    assert "Selection change / mean regret Δ" in md and "% / " in md
    csv = pl.read_csv(out / "aggregate.csv")
    assert csv.columns == tables["aggregate"].columns and csv["regret_diff"].dtype.is_float()
    assert "\u2212" not in (out / "run_effects.tex").read_text(encoding="utf-8")
    assert "[" in (out / "matching_path.md").read_text(encoding="utf-8")
