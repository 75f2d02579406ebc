"""Reactive outcomes in the warehouse.

Every candidate, both kinds keyed alike, the rule per study data, the identity (recorded future as
reactive traffic), sparse viewer paths and an unchanged funnel.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import duckdb
import numpy as np
import pandas as pd
import pyarrow as pa
import pytest

import ingest.evaluate as evaluate_module
from ingest import arrow_records
from ingest.config import load_config
from ingest.driver import evaluate_external
from ingest.evaluate import ScenarioTask, scenario_dimension_shard
from ingest.forecast_export import joint_forecast_table, write_forecast_table
from ingest.study_data import load_study_data, prepare_data
from planner.config import PlannerConfig
from records.reactive import ReactiveTraffic
from scenarios.strata import classify_stratum
from tests.ingest.test_executors import speed_forecast
from tests.support.reactive_checks import assert_reactive_outcomes_complete
from tests.support.study_files import small_config, warehouse_rows
from tests.support.warehouse_builder import build_warehouse, dimension_tables, make_scenes

CONFIG = PlannerConfig()
OUTCOME_COLUMNS = ("overlap", "clearance_cost", "cost", "regret")
KEY = ["scenario_id", "candidate_id", "footprint_scale", "horizon_s", "clearance_reading"]


def recorded_rollout(data_root: str, config: PlannerConfig):
    """A stand-in rule: the recorded future for every candidate (the identity)."""

    def rollout(sc, cands):
        shape = (len(cands.candidate_ids), sc.n_traffic, sc.future_valid.shape[1])
        return ReactiveTraffic(
            "idm_log_replay",
            np.broadcast_to(sc.future_xy_m[1:], (*shape, 2)).copy(),
            np.broadcast_to(sc.future_heading_rad[1:], shape).copy(),
            np.broadcast_to(sc.future_valid[1:], shape).copy(),
        )

    return rollout


def scattered_rollout(data_root: str, config: PlannerConfig):
    """Traffic that answers each candidate wildly (shifted per candidate), so its outcomes differ."""

    def rollout(sc, cands):
        base = recorded_rollout(data_root, config)(sc, cands)
        shift = np.arange(len(cands.candidate_ids))[:, None, None, None] % 5 - 2.0
        return ReactiveTraffic(base.rule, base.xy_m + shift, base.heading_rad, base.valid)

    return rollout


def _frame(table: pa.Table) -> pd.DataFrame:
    return table.to_pandas().sort_values(KEY).reset_index(drop=True)


def test_every_candidate_gets_reactive_outcomes_keyed_like_the_recorded_ones() -> None:
    tables = dimension_tables(make_scenes(4, 2), CONFIG)
    rec, rea = _frame(tables["recorded_outcomes"]), _frame(tables["reactive_outcomes"])
    assert len(rea) == len(rec) > 0
    pd.testing.assert_frame_equal(rea[KEY], rec[KEY])
    assert set(rea["rule"]) == {"idm_log_replay"}  # test scenes come from no synthetic world root
    assert (rea["regret"] >= 0).all()
    assert set(rea["candidate_id"]) == set(tables["candidates"].column("candidate_id").to_pylist())
    n_traffic = sum(
        len(s.scenario.track_ids) - 1 for s in (*make_scenes(4, 2).evaluation, *make_scenes(4, 2).support_dev)
    )
    assert tables["recorded_traffic_paths"].num_rows == n_traffic


def test_recorded_future_as_reactive_traffic_stores_the_recorded_outcomes_and_no_paths(monkeypatch) -> None:
    monkeypatch.setattr(evaluate_module, "reactive_rollout", recorded_rollout)
    tables = dimension_tables(make_scenes(4, 2), CONFIG)
    rec, rea = _frame(tables["recorded_outcomes"]), _frame(tables["reactive_outcomes"])
    pd.testing.assert_frame_equal(rea[KEY + list(OUTCOME_COLUMNS)], rec[KEY + list(OUTCOME_COLUMNS)])
    assert tables["reactive_traffic_paths"].num_rows == 0  # no actor deviates


def test_reactive_paths_hold_exactly_the_deviating_actors(monkeypatch) -> None:
    monkeypatch.setattr(evaluate_module, "reactive_rollout", scattered_rollout)
    scenes = make_scenes(3, 2)
    tables = dimension_tables(scenes, CONFIG)
    paths = tables["reactive_traffic_paths"].to_pandas()
    # Oracle: shift = (c % 5) - 2 m in x and y, so every actor of candidates with c % 5 != 2 deviates.
    expected = 0
    for scene in (*scenes.evaluation, *scenes.support_dev):
        sc = scene.scenario
        n_cand = len(
            [c for c in tables["candidates"].to_pandas().itertuples() if c.scenario_id == sc.scenario_id]
        )
        expected += sum(1 for c in range(n_cand) if c % 5 != 2) * sc.n_traffic
    assert len(paths) == expected > 0
    assert paths["xy_m"].map(len).le(2 * (arrow_records.TRAFFIC_PATH_STEPS.size + 1)).all()


def test_recorded_paths_keep_exactly_the_recorded_states() -> None:
    scenes = make_scenes(3, 2)
    tables = dimension_tables(scenes, CONFIG)
    paths = tables["recorded_traffic_paths"].to_pandas().set_index(["scenario_id", "track_id"])
    steps = arrow_records.TRAFFIC_PATH_STEPS
    for scene in (*scenes.evaluation, *scenes.support_dev):
        sc = scene.scenario
        for k, track in enumerate(sc.track_ids[1:], start=1):
            row = paths.loc[(sc.scenario_id, track)]
            valid = sc.future_valid[k, steps]
            expected = [sc.history_xy_m[k, -1]] if sc.history_valid[k, -1] else []
            expected += list(sc.future_xy_m[k, steps][valid])
            np.testing.assert_allclose(
                np.asarray(row["xy_m"]).reshape(-1, 2), np.reshape(expected, (-1, 2)), atol=1e-4
            )


@pytest.fixture(scope="module")
def funnel_pair(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The same warehouse scored under log replay and under scattered reactive traffic."""
    root = tmp_path_factory.mktemp("funnel")
    kwargs = {"n_scenarios": 6, "train_sizes": (1000,), "runs_per_size": 2}
    plain = build_warehouse(root / "plain.duckdb", **kwargs)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(evaluate_module, "reactive_rollout", scattered_rollout)
        scattered = build_warehouse(root / "scattered.duckdb", **kwargs)
    return plain, scattered


FUNNEL = {
    "route_decisions": "select * from route_decisions order by all",
    "route_comparisons": "select * from route_comparisons order by all",
    "route_contrasts": (
        "select run_id, scenario_id, route_id, setting_id, cost_changed, rank_changed, preselection_changed, "
        "selection_changed, fallback, regret_joint, regret_control, overlap_joint, overlap_control "
        "from route_contrasts order by all"
    ),
    "scenario_effects": (
        "select run_id, scenario_id, setting_id, regret_diff, overlap_diff, n_routes, n_cost_changed, "
        "n_rank_changed, n_preselection_changed, n_selection_changed, n_fallback_removed, n_fallback, "
        "n_overlap_avoided, n_overlap_caused from scenario_effects order by all"
    ),
}


def test_the_funnel_and_recorded_contrasts_do_not_depend_on_reactive_outcomes(funnel_pair, tmp_path) -> None:
    plain, scattered = funnel_pair
    differs = "select sum(reactive_regret_diff) from scenario_effects"
    assert warehouse_rows(plain, differs) != warehouse_rows(
        scattered, differs
    )  # the reactive outcomes really differ
    stripped = tmp_path / "stripped.duckdb"
    shutil.copy(plain, stripped)
    con = duckdb.connect(str(stripped))
    con.execute("delete from reactive_traffic_paths; delete from reactive_outcomes")
    con.close()
    for name, sql in FUNNEL.items():
        reference = warehouse_rows(plain, sql)
        assert reference, name
        assert warehouse_rows(scattered, sql) == reference, name
        assert warehouse_rows(stripped, sql) == reference, name  # a warehouse without reactive outcomes
    assert warehouse_rows(stripped, "select count(reactive_regret_joint) from route_contrasts") == [(0,)]
    assert_reactive_outcomes_complete(plain, "idm_log_replay")


def test_real_scenario_gets_log_replay_outcomes_for_every_candidate(real_scenario, real_scenario_dir) -> None:
    root = real_scenario_dir.parent.parent  # shared/av2: real data, no synthetic world manifest
    task = ScenarioTask(
        real_scenario, "evaluation", classify_stratum(real_scenario).value, str(real_scenario_dir),
        data_root=str(root),
    )  # fmt: skip
    result = scenario_dimension_shard([task], CONFIG)
    assert not result.failures, result.failures
    rea = result.tables["reactive_outcomes"].to_pandas()
    assert set(rea["rule"]) == {"idm_log_replay"}
    assert len(rea) == result.tables["recorded_outcomes"].num_rows > 0
    assert set(rea["candidate_id"]) == set(result.tables["candidates"].column("candidate_id").to_pylist())


def _relabelled_copy(source: Path, target_root: Path, new_id: str) -> None:
    """A copy of a real AV2 scenario folder under another scenario id (the same tracks and map)."""
    out = target_root / "val" / new_id
    out.mkdir(parents=True)
    old_id = source.name
    table = pd.read_parquet(source / f"scenario_{old_id}.parquet")
    table["scenario_id"] = new_id
    table.to_parquet(out / f"scenario_{new_id}.parquet", index=False)
    shutil.copyfile(source / f"log_map_archive_{old_id}.json", out / f"log_map_archive_{new_id}.json")


def test_evaluate_av2_root_with_real_data_stores_log_replay_outcomes(real_scenario_dir, tmp_path) -> None:
    root = tmp_path / "av2"
    shutil.copytree(real_scenario_dir, root / "val" / real_scenario_dir.name)
    _relabelled_copy(real_scenario_dir, root, "00000000-0000-0000-0000-000000000001")
    (root / "train").mkdir()  # an evaluation-only root
    path = small_config(
        "demo", tmp_path / "tiny.toml", **{"n_support_dev": "1", "n_evaluation": "1", "workers": "1"}
    )
    config = load_config(path, work_dir=tmp_path / "work")
    data = load_study_data(config, root, need_train=False)
    ids = [*data.plan.support_dev_ids, *data.plan.evaluation_ids]
    forecasts = write_forecast_table(
        joint_forecast_table(
            [data.scenarios[s] for s in ids], {s: speed_forecast(data.scenarios[s]) for s in ids}
        ),
        tmp_path / "speed.parquet",
    )
    db = tmp_path / "real.duckdb"
    assert evaluate_external(config, forecasts, "speed", db_path=db, av2_root=root, train_size=1) == 0
    assert_reactive_outcomes_complete(db, "idm_log_replay")


@pytest.mark.filterwarnings("ignore:.*(scenarios asked|mixture short).*:UserWarning")
def test_a_synthetic_world_root_scores_with_the_worlds_own_rule(tmp_path) -> None:
    path = small_config(
        "demo", tmp_path / "tiny.toml", **{"synth_train": "2", "synth_val": "4", "workers": "1"}
    )
    config = load_config(path, work_dir=tmp_path / "work")
    root = prepare_data(config)
    data = load_study_data(config, root, need_train=False)
    sid = data.plan.evaluation_ids[0]
    task = ScenarioTask(
        data.scenarios[sid], "evaluation", data.strata[sid], data.source_paths[sid], data_root=data.root
    )
    result = scenario_dimension_shard([task], config.planner)
    assert not result.failures, result.failures
    rea = result.tables["reactive_outcomes"].to_pandas()
    assert set(rea["rule"]) == {"synthetic_world"}
    assert len(rea) == result.tables["recorded_outcomes"].num_rows > 0
