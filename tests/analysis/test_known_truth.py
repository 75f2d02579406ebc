"""The known-truth table against independent Polars/numpy computations on the same warehouse."""

from __future__ import annotations

import duckdb
import numpy as np
import polars as pl
import pytest

from analysis.bootstrap import DEFAULT_SEED
from analysis.data import connect_read_only, load_concentration_cells, load_study_cells
from analysis.estimands import draw_resamples
from analysis.known_truth import (
    group_estimand,
    known_truth_analysis,
    load_known_truth,
    main,
    subset_cells,
)

BASE = "tau1-lam1-fp1-h6"
KEEP = ("tau1-lam1-fp1-h6", "tau4-lam1-fp1-h6", "tau1-lam0-fp1-h6")
# (run, kind, coupling): a learned group spanning both sizes, a one-run learned group, a one-run oracle
KINDS = (("n1000-s0", "learned", 0.0), ("n5000-s0", "learned", 0.0), ("n1000-s1", "learned", 1.0),
         ("n5000-s1", "oracle", 1.0))  # fmt: skip
REPLICATES = 300


@pytest.fixture(scope="module")
def kt_db(tmp_path_factory):
    """The builder's warehouse with forecaster kinds, oracle dependence and world differences added."""
    from tests.support.warehouse_builder import build_warehouse, settings_by_id
    from warehouse.connection import connect

    path = build_warehouse(
        tmp_path_factory.mktemp("kt") / "results.duckdb",
        n_scenarios=10,
        settings=settings_by_id(KEEP),
        seed=3,
    )
    rng = np.random.default_rng(5)
    con = connect(path)
    try:
        con.executemany("insert into run_forecasters values (?, ?, ?)", [list(k) for k in KINDS])
        for j in range(10):
            mi = float(rng.uniform(0.0, 1.0))
            con.execute(
                "insert into oracle_dependence values ('n5000-s1', ?, 256, 3, 4, 1.0, 1.5, ?, ?, 2.0, ?)",
                [f"syn-{j:05d}", mi, mi - 0.02, bool(j % 3)],
            )
            for c in (0.5, 1.0):
                con.execute(
                    "insert into world_differences values (?, 0, ?, ?, ?)",
                    [c, f"syn-{j:05d}", float(rng.uniform(0, 3)), float(rng.uniform(0, 2))],
                )
    finally:
        con.close()
    return path


@pytest.fixture(scope="module")
def analysed(kt_db):
    con = connect_read_only(kt_db)
    try:
        cells = load_study_cells(con)
        conc = load_concentration_cells(con, cells.axes)
        inputs = load_known_truth(con, cells.axes)
    finally:
        con.close()
    table, rows = known_truth_analysis(inputs, cells, conc, REPLICATES)
    return cells, conc, inputs, table, rows


def _marts(path) -> tuple[pl.DataFrame, pl.DataFrame]:
    con = duckdb.connect(str(path), read_only=True)
    try:
        effects = con.sql(f"select * from mart_scenario_effects where setting_id = '{BASE}'").pl()
        conc = con.sql(f"select * from mart_scenario_concentration where setting_id = '{BASE}'").pl()
    finally:
        con.close()
    kinds = pl.DataFrame(
        {"run_id": [k[0] for k in KINDS], "forecaster_kind": [k[1] for k in KINDS],
         "world_coupling": [k[2] for k in KINDS]}
    )  # fmt: skip
    return effects.join(kinds, on="run_id"), conc.join(kinds, on="run_id")


def test_groups_and_point_estimates_match_polars(kt_db, analysed):
    _, _, inputs, table, _ = analysed
    assert [(g.world_coupling, g.forecaster_kind, g.run_idx.size) for g in inputs.groups] == [
        (0.0, "learned", 2), (1.0, "learned", 1), (1.0, "oracle", 1)
    ]  # fmt: skip
    effects, conc = _marts(kt_db)
    expected = (
        effects.group_by("world_coupling", "forecaster_kind")
        .agg(
            pl.col("regret_diff").mean(),
            (pl.col("n_selection_changed").sum() / pl.col("n_routes").sum()).alias("selection_changed_rate"),
            (pl.col("n_cost_changed").sum() / pl.col("n_routes").sum()).alias("cost_changed_rate"),
            (pl.col("n_rank_changed").sum() / pl.col("n_routes").sum()).alias("rank_changed_rate"),
            pl.col("scenario_id").n_unique().alias("n_scenarios"),
        )
        .join(
            conc.group_by("world_coupling", "forecaster_kind").agg(
                pl.col("neff_joint").mean(), pl.col("neff_control").mean()
            ),
            on=["world_coupling", "forecaster_kind"],
        )
        .sort("world_coupling", "forecaster_kind")
    )
    got = table.filter(pl.col("run_id").is_null()).sort("world_coupling", "forecaster_kind")
    for col in ("regret_diff", "selection_changed_rate", "cost_changed_rate", "rank_changed_rate",
                "neff_joint", "neff_control"):  # fmt: skip
        np.testing.assert_allclose(got[col].to_numpy(), expected[col].to_numpy(), rtol=1e-9, err_msg=col)
    assert got["n_scenarios"].to_list() == expected["n_scenarios"].to_list()
    per_run = table.filter(pl.col("run_id").is_not_null()).sort("run_id")
    by_run = effects.group_by("run_id").agg(pl.col("regret_diff").mean()).sort("run_id")
    np.testing.assert_allclose(per_run["regret_diff"].to_numpy(), by_run["regret_diff"].to_numpy(), rtol=1e-9)


def test_world_measures_match_polars(kt_db, analysed):
    table = analysed[3]
    con = duckdb.connect(str(kt_db), read_only=True)
    try:
        dep = con.sql("select * from oracle_dependence").pl()
        diff = con.sql("select * from world_differences").pl()
    finally:
        con.close()
    at1 = table.filter((pl.col("world_coupling") == 1.0) & pl.col("run_id").is_null())
    for row in at1.iter_rows(named=True):  # the world's dependence, whichever forecaster
        assert row["mutual_information_bits"] == pytest.approx(dep["mutual_information_bits"].mean())
        assert row["mutual_information_mm_bits"] == pytest.approx(dep["mutual_information_mm_bits"].mean())
        assert row["recorded_in_support_share"] == pytest.approx(dep["recorded_in_support"].mean())
        sub = diff.filter(pl.col("world_coupling") == 1.0)
        assert row["sensitive_share"] == pytest.approx((sub["max_difference_m"] > 1.0).mean())
        assert row["av_sensitive_share"] == pytest.approx((sub["av_max_difference_m"] > 1.0).mean())
    at0 = table.filter(pl.col("world_coupling") == 0.0)
    assert at0["mutual_information_bits"].is_null().all()  # no oracle run in that world
    assert at0["sensitive_share"].is_null().all()  # the reference world is not compared with itself


def test_fixed_run_interval_matches_a_numpy_bootstrap(analysed):
    cells, conc, inputs, table, _ = analysed
    group = inputs.groups[1]  # (1.0, learned): one run
    sub, _ = subset_cells(cells, conc, (BASE,), group.run_idx)
    counts = draw_resamples(sub.axes, REPLICATES, DEFAULT_SEED).scenario_counts.astype(np.float64)
    x, present = sub.regret_diff[0, 0], sub.present[0, 0].astype(np.float64)
    reps = (counts @ x) / (counts @ present)
    lo, hi = np.quantile(reps, [0.025, 0.975])
    row = table.filter(pl.col("run_id") == sub.axes.run_ids[0]).row(0, named=True)
    assert row["fixed_run_lo"] == pytest.approx(lo, rel=1e-5)
    assert row["fixed_run_hi"] == pytest.approx(hi, rel=1e-5)
    assert row["fixed_run_lo"] <= row["regret_diff"] <= row["fixed_run_hi"]


def test_one_run_group_crossed_equals_fixed_run(analysed):
    table = analysed[3].filter(pl.col("forecaster_kind") == "oracle")
    group, run = table.filter(pl.col("run_id").is_null()), table.filter(pl.col("run_id").is_not_null())
    assert group["crossed_lo"][0] == pytest.approx(run["fixed_run_lo"][0])
    assert group["crossed_hi"][0] == pytest.approx(run["fixed_run_hi"][0])


def test_cli_stores_group_named_rows_and_reruns_identically(kt_db, capsys):
    main(["--db", str(kt_db), "--replicates", "50", "--json"])
    first = pl.read_json(capsys.readouterr().out.encode())
    main(["--db", str(kt_db), "--replicates", "50", "--json"])
    assert pl.read_json(capsys.readouterr().out.encode()).equals(first)
    con = duckdb.connect(str(kt_db), read_only=True)
    try:
        stored = con.sql("select * from intervals where estimand like 'known_truth.%'").pl()
    finally:
        con.close()
    name = group_estimand("regret_diff", 1.0, "oracle")
    assert name == "known_truth.regret_diff@1/oracle"
    crossed = stored.filter(
        (pl.col("estimand") == name) & (pl.col("method") == "crossed") & pl.col("train_size").is_null()
    )
    assert crossed.height == 1
    oracle = first.filter((pl.col("forecaster_kind") == "oracle") & pl.col("run_id").is_null())
    assert crossed["estimate"][0] == pytest.approx(oracle["regret_diff"][0])
    assert (
        stored.select("estimand", "setting_id", "train_size", "run_id", "method").is_duplicated().sum() == 0
    )


def test_warehouse_without_kinds_is_refused(tmp_path):
    from tests.support.warehouse_builder import build_warehouse, settings_by_id

    path = build_warehouse(tmp_path / "plain.duckdb", n_scenarios=4, runs_per_size=1, train_sizes=(1000,),
                           settings=settings_by_id((BASE,)))  # fmt: skip
    with pytest.raises(SystemExit, match="no run has a world coupling"):
        main(["--db", str(path), "--replicates", "20"])
