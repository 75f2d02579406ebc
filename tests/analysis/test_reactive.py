"""Reactive analysis: agreement against an oracle, the identity, and what is stored.

The agreement table is checked against a polars oracle over the base tables; the recorded future as
reactive traffic gives the recorded intervals exactly.
"""

from __future__ import annotations

from pathlib import Path

import duckdb
import numpy as np
import polars as pl
import pytest

import ingest.evaluate as evaluate_module
from analysis.reactive import AGREEMENT_ESTIMAND, REACTIVE_ESTIMAND
from analysis.tables import build_all_tables
from tests.ingest.test_reactive_ingest import recorded_rollout
from tests.support.warehouse_builder import build_warehouse

KWARGS = {"n_scenarios": 6, "train_sizes": (1000, 5000), "runs_per_size": 2}
REPLICATES = 60


@pytest.fixture(scope="module")
def plain(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, pl.DataFrame]]:
    db = build_warehouse(tmp_path_factory.mktemp("reactive") / "plain.duckdb", **KWARGS)
    return db, build_all_tables(db, None, replicates=REPLICATES)


@pytest.fixture(scope="module")
def identity(tmp_path_factory: pytest.TempPathFactory) -> dict[str, pl.DataFrame]:
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(evaluate_module, "reactive_rollout", recorded_rollout)
        db = build_warehouse(tmp_path_factory.mktemp("identity") / "identity.duckdb", **KWARGS)
    return build_all_tables(db, None, replicates=REPLICATES, store=False)


def _base(db: Path, sql: str) -> pl.DataFrame:
    con = duckdb.connect(str(db), read_only=True)
    try:
        return con.sql(sql).pl()
    finally:
        con.close()


def oracle_agreement(db: Path) -> pl.DataFrame:
    """Agreement counts per reported setting and training size, from decisions and both outcome tables."""
    decisions = _base(
        db,
        "select run_id, scenario_id, route_id, setting_id, arm, selected_candidate_id from route_decisions",
    )
    settings = _base(db, "select setting_id, footprint_scale, horizon_s, reported from settings")
    reading = _base(db, "select clearance_reading from planner_config")["clearance_reading"][0]
    outcome_sql = (
        "select scenario_id, candidate_id, footprint_scale, horizon_s, regret, overlap from {t} "
        "where clearance_reading = '{r}'"
    )
    recorded = _base(db, outcome_sql.format(t="recorded_outcomes", r=reading))
    reactive = _base(db, outcome_sql.format(t="reactive_outcomes", r=reading)).rename(
        {"regret": "reactive_regret", "overlap": "reactive_overlap"}
    )
    evaluation = _base(db, "select scenario_id from scenarios where split_role = 'evaluation'")
    runs = _base(db, "select run_id, train_size from runs")
    joined = (
        decisions.join(evaluation, on="scenario_id")
        .join(settings.filter(pl.col("reported")), on="setting_id")
        .rename({"selected_candidate_id": "candidate_id"})
        .join(recorded, on=["scenario_id", "candidate_id", "footprint_scale", "horizon_s"])
        .join(reactive, on=["scenario_id", "candidate_id", "footprint_scale", "horizon_s"])
    )
    keys = ["run_id", "scenario_id", "route_id", "setting_id"]
    joint = joined.filter(pl.col("arm") == "joint").drop("arm")
    control = joined.filter(pl.col("arm") == "control").drop("arm")
    routes = joint.join(control, on=keys, suffix="_c").filter(
        pl.col("candidate_id") != pl.col("candidate_id_c")
    )
    routes = routes.join(runs, on="run_id").with_columns(
        (
            np.sign(pl.col("regret_c") - pl.col("regret"))
            * np.sign(pl.col("reactive_regret_c") - pl.col("reactive_regret"))
        ).alias("agree"),
        ((pl.col("overlap") & ~pl.col("reactive_overlap")).cast(pl.Int64)
         + (pl.col("overlap_c") & ~pl.col("reactive_overlap_c")).cast(pl.Int64)).alias("avoids"),
        ((pl.col("reactive_overlap") & ~pl.col("overlap")).cast(pl.Int64)
         + (pl.col("reactive_overlap_c") & ~pl.col("overlap_c")).cast(pl.Int64)).alias("causes"),
        (pl.col("overlap").cast(pl.Int64) + pl.col("overlap_c").cast(pl.Int64)).alias("recorded_overlaps"),
    )  # fmt: skip
    agg = [
        pl.len().alias("n_sign_compared"),
        (pl.col("agree") > 0).sum().alias("n_sign_agree"),
        (pl.col("agree") < 0).sum().alias("n_sign_disagree"),
        pl.col("recorded_overlaps").sum().alias("n_changed_recorded_overlaps"),
        pl.col("avoids").sum().alias("n_changed_reactive_avoids"),
        pl.col("causes").sum().alias("n_changed_reactive_causes"),
    ]
    per_size = routes.group_by("setting_id", "train_size").agg(agg)
    pooled = routes.group_by("setting_id").agg(agg).with_columns(pl.lit(None, pl.Int32).alias("train_size"))
    return pl.concat(
        [per_size.with_columns(pl.col("train_size").cast(pl.Int32)), pooled.select(per_size.columns)]
    )


def test_agreement_table_matches_the_oracle_over_the_base_tables(plain) -> None:
    db, tables = plain
    expected = oracle_agreement(db)
    columns = list(expected.columns)
    got = tables["reactive_agreement"].filter(pl.col("n_sign_compared") > 0).select(columns)
    sort = ["setting_id", "train_size"]
    assert got.height == expected.height > 0
    assert (
        got.sort(sort, nulls_last=True)
        .cast(dict.fromkeys(columns[2:], pl.Int64))
        .equals(expected.sort(sort, nulls_last=True).cast(dict.fromkeys(columns[2:], pl.Int64)))
    )
    rate = tables["reactive_agreement"].filter(pl.col("n_sign_compared") > 0)
    assert (rate["sign_agreement_rate"] == rate["n_sign_agree"] / rate["n_sign_compared"]).all()


def test_reactive_intervals_are_stored_for_every_method(plain) -> None:
    db, tables = plain
    stored = _base(db, "select estimand, method, count(*) as n from intervals group by all")
    methods = set(stored.filter(pl.col("estimand") == REACTIVE_ESTIMAND)["method"].to_list())
    assert methods == {"fixed_run", "crossed", "stratified", "seed_t"}
    assert stored.filter(pl.col("estimand") == AGREEMENT_ESTIMAND).height == 1
    assert {"reactive_aggregate", "reactive_run_effects", "reactive_agreement"} <= set(tables)
    assert tables["reactive_run_effects"].height == 4


def test_recorded_future_as_reactive_traffic_gives_the_recorded_intervals(identity) -> None:
    rows = identity["intervals"]
    keys = ["setting_id", "train_size", "run_id", "method"]
    reactive = rows.filter(pl.col("estimand") == REACTIVE_ESTIMAND).drop("estimand")
    recorded = (
        rows.filter(pl.col("estimand") == "regret_diff")
        .drop("estimand")
        .join(reactive.select(keys), on=keys, how="semi", nulls_equal=True)
    )
    assert reactive.height == recorded.height > 0
    assert reactive.sort(keys, nulls_last=True).equals(recorded.sort(keys, nulls_last=True))
    agreement = identity["reactive_agreement"]
    assert agreement["n_sign_disagree"].sum() == 0 and agreement["n_sign_agree"].sum() > 0
    assert agreement["n_changed_reactive_avoids"].sum() == agreement["n_changed_reactive_causes"].sum() == 0
    aggregate = identity["reactive_aggregate"]
    assert (aggregate[REACTIVE_ESTIMAND] == aggregate["recorded_regret_diff"]).all()
