"""Calibration on pools with a known truth: the study's intervals cover it, a too-narrow one does not."""

from __future__ import annotations

import duckdb
import numpy as np
import polars as pl
import pytest
from scipy import stats

from analysis.calibration import Pool, calibrate, draw_study, main, study_rule

N_POOL, SIZE, STUDIES, B = 2_000, 80, 200, 300


def _pool() -> Pool:
    """Setting 'effect': normal scenario effects with mean ~0.3; 'null': the same centred to mean 0."""
    rng = np.random.default_rng(11)
    x = rng.normal(0.3, 1.0, N_POOL)
    routes = rng.integers(1, 4, N_POOL).astype(np.float64)
    changed = rng.binomial(routes.astype(np.int64), 0.2).astype(np.float64)
    ones = np.ones(N_POOL)
    return Pool(
        "pool",
        ("effect", "null"),
        rng.integers(0, 3, N_POOL),
        {"regret_diff": np.stack([x, x - x.mean()]), "selection_change_rate": np.stack([changed, changed])},
        {"regret_diff": np.stack([ones, ones]), "selection_change_rate": np.stack([routes, routes])},
    )


def _narrow(*args) -> pl.DataFrame:
    """The study's interval shrunk to 40% of its width around the estimate: deliberately wrong."""
    rows = study_rule(*args)
    return rows.with_columns(
        lo=pl.col("estimate") - 0.4 * (pl.col("estimate") - pl.col("lo")),
        hi=pl.col("estimate") + 0.4 * (pl.col("hi") - pl.col("estimate")),
    )


@pytest.fixture(scope="module")
def pool() -> Pool:
    return _pool()


@pytest.fixture(scope="module")
def correct(pool) -> pl.DataFrame:
    return calibrate(pool, (SIZE,), STUDIES, B, seed=3)


def test_population_value_is_the_pool_value(pool, correct):
    effect = correct.filter((pl.col("setting_id") == "effect") & (pl.col("estimand") == "regret_diff"))
    assert effect["population_value"].to_list() == pytest.approx([pool.numer["regret_diff"][0].mean()] * 2)
    rate = correct.filter(pl.col("estimand") == "selection_change_rate")["population_value"][0]
    assert rate == pytest.approx(
        pool.numer["selection_change_rate"][0].sum() / pool.denom["selection_change_rate"][0].sum()
    )


def test_correct_intervals_cover_near_nominal(correct):
    assert correct["n_valid"].to_list() == [STUDIES] * correct.height
    # 200 studies: Monte Carlo sd of a 95% coverage is 1.5 points; the percentile bootstrap of a
    # mean at n = 80 undercovers by about one point.
    assert correct["coverage"].min() >= 0.89, correct
    assert correct["coverage"].max() <= 0.99, correct


def test_too_narrow_intervals_are_caught(pool):
    narrow = calibrate(pool, (SIZE,), STUDIES, B, seed=3, rule=_narrow)
    # at 40% of the width a normal interval covers 2 Phi(0.4 * 1.96) - 1 = 57%
    assert narrow["coverage"].max() <= 0.75, narrow


def test_power_follows_normal_theory_and_null_is_one_minus_coverage(pool, correct):
    regret = correct.filter(pl.col("estimand") == "regret_diff")
    x = pool.numer["regret_diff"][0]
    z = abs(x.mean()) / (x.std() / np.sqrt(SIZE))
    expected = stats.norm.cdf(z - 1.96) + stats.norm.cdf(-z - 1.96)
    for row in regret.filter(pl.col("setting_id") == "effect").iter_rows(named=True):
        assert row["power"] == pytest.approx(expected, abs=0.12)
    for row in regret.filter(pl.col("setting_id") == "null").iter_rows(named=True):
        assert row["population_value"] == pytest.approx(0.0, abs=1e-12)
        assert row["power"] == pytest.approx(1.0 - row["coverage"])  # excluding 0 = missing the truth


def test_power_grows_with_size_and_reruns_are_identical(pool, correct):
    larger = calibrate(pool, (SIZE, 4 * SIZE), 60, 200, seed=3)
    effect = larger.filter((pl.col("setting_id") == "effect") & (pl.col("estimand") == "regret_diff"))
    by_size = effect.group_by("n_scenarios").agg(pl.col("power").mean()).sort("n_scenarios")
    assert by_size["power"][1] > by_size["power"][0]
    assert calibrate(pool, (SIZE, 4 * SIZE), 60, 200, seed=3).equals(larger)


def test_draws_without_replacement_are_distinct_and_fall_back_at_pool_size():
    rng = np.random.default_rng(0)
    idx = draw_study(rng, 50, 40, with_replacement=False)
    assert np.unique(idx).size == 40
    assert draw_study(rng, 50, 80, with_replacement=False).size == 80


def test_cli_on_a_warehouse_writes_interval_calibration(tmp_path, capsys):
    from tests.support.warehouse_builder import build_warehouse, settings_by_id
    from warehouse.connection import connect

    keep = ("tau1-lam1-fp1-h6", "tau4-lam1-fp1-h6", "tau2-lam1-fp1-h6")
    path = build_warehouse(tmp_path / "pool.duckdb", n_scenarios=10, train_sizes=(256,), runs_per_size=1,
                           settings=settings_by_id(keep))  # fmt: skip
    con = connect(path)
    con.execute("insert into run_forecasters values ('n256-s0', 'oracle', 1.0)")
    con.close()
    args = ["--db", str(path), "--sizes", "6,10,30", "--studies", "15", "--replicates", "40",
            "--without-replacement", "--json"]  # fmt: skip
    main(args)
    first = pl.read_json(capsys.readouterr().out.encode())
    main(args)
    assert pl.read_json(capsys.readouterr().out.encode()).equals(first)
    ro = duckdb.connect(str(path), read_only=True)
    try:
        stored = ro.sql("select * from interval_calibration order by all").pl()
        sweep = ro.sql("select setting_id from settings where is_base or in_tau_sweep").pl()
    finally:
        ro.close()
    assert stored.height == first.height  # replaced, not appended
    assert set(stored["setting_id"]) == set(sweep["setting_id"])
    sampling = dict(stored.select("n_scenarios", "sampling").unique().iter_rows())
    assert sampling == {6: "without_replacement", 10: "with_replacement", 30: "with_replacement"}
    assert set(stored["run_id"]) == {"n256-s0"} and set(stored["pool_size"]) == {10}
