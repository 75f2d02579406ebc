"""Executors: results in input order, and the Ray path writes the same warehouse as the local pool.

The end-to-end comparison needs no training: constant-velocity-like forecasts are written in the
external contract and ingested twice, once per executor.
"""

from __future__ import annotations

import re
from pathlib import Path

import duckdb
import numpy as np
import pytest

from ingest.config import load_config, packaged_config
from ingest.driver import evaluate_external
from ingest.executors import LocalExecutor, make_executor
from ingest.forecast_export import joint_forecast_table, write_forecast_table
from ingest.study_data import load_study_data, prepare_data
from records.forecast import JointForecast
from records.scenario import CURRENT_STEP, N_FUTURE_STEPS, STEP_S, Scenario
from warehouse.catalogue import RUN_DIMENSIONS, RUN_FACTS

SPEED_FACTORS = np.array([1.0, 0.0, 0.5, 0.8, 1.2, 1.5])
PROBS = np.array([0.3, 0.1, 0.15, 0.15, 0.2, 0.1])
COMPARED_TABLES = (*RUN_DIMENSIONS, *RUN_FACTS, "ingest_shards")


def _square(x: int) -> int:
    return x * x


def _pair(a: int, b: str) -> str:
    return f"{b}{a}"


@pytest.mark.parametrize("workers", [1, 2])
def test_local_executor_keeps_input_order(workers: int) -> None:
    with LocalExecutor(workers) as ex:
        assert list(ex.map(_square, [(k,) for k in range(7)])) == [k * k for k in range(7)]
        assert list(ex.map(_pair, [(1, "a"), (2, "b")])) == ["a1", "b2"]
        assert list(ex.map(_square, [])) == []


def test_make_executor_rejects_unknown_kinds_and_stray_addresses() -> None:
    with pytest.raises(ValueError, match="unknown executor 'dask'"):
        make_executor("dask")
    with pytest.raises(ValueError, match="Ray executor only"):
        make_executor("local", address="ray://head:10001")
    with pytest.raises(ValueError, match="workers must be >= 1"):
        LocalExecutor(0)


def speed_forecast(sc: Scenario) -> JointForecast:
    """Six scene modes: every agent at a scaled copy of its last velocity (mode 0 = constant velocity)."""
    t_s = STEP_S * np.arange(1, N_FUTURE_STEPS + 1)
    start = sc.history_xy_m[:, CURRENT_STEP]  # (N, 2)
    velocity = sc.history_velocity_mps[:, CURRENT_STEP]  # (N, 2)
    xy = (
        start[None, :, None]
        + SPEED_FACTORS[:, None, None, None] * velocity[None, :, None] * t_s[None, None, :, None]
    )
    return JointForecast(av_xy_m=xy[:, 0], traffic_xy_m=xy[:, 1:], probs=PROBS)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory):
    root = tmp_path_factory.mktemp("executors")
    text = packaged_config("demo").read_text()
    for key, value in {"synth_train": "4", "synth_val": "18", "n_support_dev": "5", "n_evaluation": "8",
                       "shard_size": "3", "workers": "1"}.items():  # fmt: skip
        text, n = re.subn(rf"(?m)^{key} = .*$", f"{key} = {value}", text)
        assert n == 1, key
    (root / "tiny.toml").write_text(text)
    config = load_config(root / "tiny.toml", work_dir=root / "work")
    data = load_study_data(config, prepare_data(config), need_train=False)
    ids = [*data.plan.support_dev_ids, *data.plan.evaluation_ids]
    path = write_forecast_table(
        joint_forecast_table(
            [data.scenarios[s] for s in ids], {s: speed_forecast(data.scenarios[s]) for s in ids}
        ),
        root / "speed.parquet",
    )
    return config, path, root


def _table_rows(db: Path) -> dict[str, list[tuple]]:
    con = duckdb.connect(str(db), read_only=True)
    try:
        out = {}
        for table in COMPARED_TABLES:
            columns = [
                c
                for c in con.table(table).columns
                if c not in ("completed_at", "config_json", "joint_checkpoint")
            ]
            out[table] = con.execute(f"select {', '.join(columns)} from {table} order by all").fetchall()
        return out
    finally:
        con.close()


def test_ray_executor_writes_the_same_records_as_the_local_pool(tiny) -> None:
    pytest.importorskip("ray")
    from ingest.executors import RayExecutor

    config, forecasts, root = tiny
    with LocalExecutor(1) as local:
        evaluate_external(
            config, forecasts, "speed", db_path=root / "local.duckdb", executor=local, train_size=1
        )
    with RayExecutor(workers=2) as ray_executor:
        assert list(ray_executor.map(_square, [(k,) for k in range(5)])) == [0, 1, 4, 9, 16]
        evaluate_external(
            config, forecasts, "speed", db_path=root / "ray.duckdb", executor=ray_executor, train_size=1
        )
    local_rows, ray_rows = _table_rows(root / "local.duckdb"), _table_rows(root / "ray.duckdb")
    assert all(local_rows[t] for t in ("route_decisions", "traffic_costs", "mode_probs")), (
        "nothing was evaluated"
    )
    for table in COMPARED_TABLES:
        assert local_rows[table] == ray_rows[table], table
    from tests.support.reactive_checks import assert_reactive_outcomes_complete  # issue 15

    for db in (root / "local.duckdb", root / "ray.duckdb"):
        assert_reactive_outcomes_complete(db, "synthetic_world")


def test_training_dispatched_to_ray_gives_the_local_weights(tmp_path: Path) -> None:
    """`pairing train --executor ray`: the same seed gives bit-identical checkpoints on either executor."""
    pytest.importorskip("ray")
    import dataclasses

    import torch

    from ingest.executors import RayExecutor
    from pairing.study import train_runs

    text = packaged_config("demo").read_text()
    for key, value in {
        "synth_train": "12",
        "synth_val": "12",
        "train_sizes": "[4, 8]",
        "n_checkpoint_val": "2",
        "n_support_dev": "2",
        "n_evaluation": "4",
        "max_epochs": "1",
        "workers": "1",
    }.items():
        text, n = re.subn(rf"(?m)^{key} = .*$", f"{key} = {value}", text)
        assert n == 1, key
    (tmp_path / "tiny.toml").write_text(text)
    config = load_config(tmp_path / "tiny.toml", work_dir=tmp_path / "local")
    data = load_study_data(config, prepare_data(config))
    on_ray = dataclasses.replace(config, work_dir=tmp_path / "ray")
    with LocalExecutor(1) as local:
        train_runs(config, data, train_sizes=[4], seeds=[17], executor=local)
    with RayExecutor(workers=2) as ray_executor:
        train_runs(on_ray, data, train_sizes=[4], seeds=[17], executor=ray_executor)
    for kind in ("joint", "marginal"):
        a = torch.load(config.checkpoint_path("n4-s17", kind), weights_only=False)
        b = torch.load(on_ray.checkpoint_path("n4-s17", kind), weights_only=False)
        weights_a, weights_b = a["best_model_state"], b["best_model_state"]
        assert weights_a.keys() == weights_b.keys()
        assert all(torch.equal(weights_a[k], weights_b[k]) for k in weights_a), kind
