"""`pairing validate` at a tiny size: two worlds, one epoch, the oracle beside the learned run.

Checks what the known-truth analysis reads: every run of the combined warehouse names its forecaster
kind and world coupling, the oracle's dependence rows cover the evaluation scenarios, the worlds'
differences are recorded per scene, and a rerun changes no table (every step skips what is done).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from ingest.config import load_config
from pairing.validate import run_validate, world_tag
from tests.support.study_files import small_config, warehouse_rows

SIZES = {"synth_train": "8", "synth_val": "14", "train_sizes": "[4]", "n_checkpoint_val": "2",
         "n_support_dev": "4", "n_evaluation": "6", "seeds": "[17]", "max_epochs": "1", "workers": "1",
         "shard_size": "3"}  # fmt: skip
COUPLINGS = (0.0, 1.0)


@pytest.fixture(scope="module")
def validated(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    work = tmp_path_factory.mktemp("validate")
    path = small_config("known_truth", work / "tiny.toml", **SIZES)
    config = load_config(path, work_dir=work / "study")
    assert run_validate(config, couplings=COUPLINGS, n_draws=16) == 0
    return path, work / "study" / "results.duckdb"


def test_every_run_has_its_forecaster_kind_and_world(validated: tuple[Path, Path]) -> None:
    _, db = validated
    rows = warehouse_rows(
        db, "select run_id, forecaster_kind, world_coupling from run_forecasters order by all"
    )
    expected = sorted(
        (f"{world_tag(c)}/{run}", kind, c) for c in COUPLINGS for run, kind in (("n4-s17", "learned"),
                                                                              ("oracle", "oracle"))
    )  # fmt: skip
    assert rows == expected
    assert warehouse_rows(db, "select count(*) from runs") == [(len(expected),)]
    # the oracle's control re-pairs all six modes; trained runs keep the default (no row)
    assert warehouse_rows(db, "select run_id, fixed_mode from run_controls order by all") == [
        (f"{world_tag(c)}/oracle", None) for c in COUPLINGS
    ]


def test_oracle_dependence_covers_the_evaluation_scenarios(validated: tuple[Path, Path]) -> None:
    _, db = validated
    per_world = warehouse_rows(
        db,
        "select f.world_coupling, count(*), min(d.n_draws), max(d.n_draws), "
        "bool_and(d.mutual_information_bits >= 0) from oracle_dependence as d "
        "join run_forecasters as f using (run_id) group by all order by all",
    )
    evaluated = warehouse_rows(db, "select count(*) from scenarios where split_role = 'evaluation'")[0][0]
    assert [(c, n, lo, hi, ok) for c, n, lo, hi, ok in per_world] == [
        (c, evaluated // len(COUPLINGS), 16, 16, True) for c in COUPLINGS
    ]
    # the views work across worlds: every run has its base-setting effect over its own scenarios
    effects = warehouse_rows(
        db, "select run_id, n_scenarios from run_effects join settings using (setting_id) where is_base"
    )
    forecasters = warehouse_rows(db, "select * from run_forecasters")
    assert sorted(effects) == sorted((r, evaluated // len(COUPLINGS)) for r, _, _ in forecasters)


def test_world_differences_are_recorded_per_scene(validated: tuple[Path, Path]) -> None:
    _, db = validated
    rows = warehouse_rows(
        db,
        "select world_coupling, reference_coupling, count(*), min(max_difference_m) >= 0 "
        "from world_differences group by all",
    )
    evaluated = warehouse_rows(db, "select count(*) from scenarios where split_role = 'evaluation'")[0][0]
    assert rows == [(1.0, 0.0, evaluated // len(COUPLINGS), True)]


def test_a_rerun_skips_everything_and_rebuilds_identical_tables(validated: tuple[Path, Path]) -> None:
    path, db = validated
    tables = (
        "runs",
        "run_forecasters",
        "mode_probs",
        "route_decisions",
        "oracle_dependence",
        "world_differences",
    )
    queries = {
        t: f"select * exclude (config_json) from {t} order by all"
        if t == "runs"
        else f"select * from {t} order by all"
        for t in tables
    }
    before = {t: warehouse_rows(db, sql) for t, sql in queries.items()}
    config = load_config(path, work_dir=db.parent)
    assert run_validate(config, couplings=COUPLINGS, n_draws=16) == 0
    after = {t: warehouse_rows(db, sql) for t, sql in queries.items()}
    assert after == before
