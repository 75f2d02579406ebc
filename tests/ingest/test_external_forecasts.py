"""Bring-your-own forecasts: the export -> re-ingest round trip, validation, and the control's fixed pair.

One tiny study (one run, one epoch) is trained and evaluated once per module; its run is exported in
the contract and re-ingested under new names.
"""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import duckdb
import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ingest.config import load_config, packaged_config
from ingest.driver import evaluate_external
from ingest.external_forecasts import (
    ForecastFileError,
    load_external_forecasts,
    marginals_of_joint,
)
from ingest.forecast_export import joint_forecast_table
from ingest.input_digests import InputChangedError
from ingest.study_data import load_study_data
from pairing.cli import main
from planner.conditioning import collapse_control, condition_joint
from records.forecast import N_MODES, JointForecast

pytestmark = pytest.mark.slow
RUN = "n8-s17"
TOLERANCE = 1e-9


def tiny_config_text() -> str:
    """The demo config shrunk to one run of one epoch on a few dozen scenes."""
    text = packaged_config("demo").read_text()
    for key, value in {
        "synth_train": "16", "synth_val": "28", "train_sizes": "[8]", "n_checkpoint_val": "4",
        "n_support_dev": "6", "n_evaluation": "12", "seeds": "[17]", "max_epochs": "1",
        "replicates": "50", "shard_size": "4", "workers": "1",
    }.items():  # fmt: skip
        text, n = re.subn(rf"(?m)^{key} = .*$", f"{key} = {value}", text)
        assert n == 1, key
    return text


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Train and evaluate the run, export it, and re-ingest it as 'ext' (default fixed mode 0)."""
    root = tmp_path_factory.mktemp("byo")
    config = root / "tiny.toml"
    config.write_text(tiny_config_text())
    work = root / "work"
    common = ["--config", str(config), "--work-dir", str(work)]
    assert main(["train", *common]) == 0
    assert main(["evaluate", *common]) == 0
    joint, marginal = root / "joint.parquet", root / "marginal.parquet"
    assert (
        main(
            [
                "forecasts",
                "export",
                *common,
                "--run",
                RUN,
                "--out",
                str(joint),
                "--marginal-out",
                str(marginal),
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "evaluate",
                *common,
                "--forecasts",
                str(joint),
                "--marginal-forecasts",
                str(marginal),
                "--name",
                "ext",
                "--train-size",
                "8",
            ]
        )
        == 0
    )
    return {
        "config": config,
        "work": work,
        "db": work / "results.duckdb",
        "joint": joint,
        "marginal": marginal,
    }


def _rows(db: Path, sql: str, run: str) -> list[tuple]:
    con = duckdb.connect(str(db), read_only=True)
    try:
        return con.execute(sql, [run]).fetchall()
    finally:
        con.close()


COMPARED = {
    "route_decisions": (
        "scenario_id, route_id, setting_id, arm",
        "preselected_candidate_id, selected_candidate_id, preselected_cost, selected_cost, fallback",
    ),
    "candidate_weights": ("scenario_id, candidate_id, setting_id, arm, mode", "weight"),
    "scenario_effects": ("scenario_id, setting_id", "regret_joint, regret_control, regret_diff"),
    "fallback_costs": ("scenario_id, candidate_id, footprint_scale", "collision_probability, clearance_cost"),
}  # fmt: skip


def _assert_same_records(db: Path, run_a: str, run_b: str, tables=COMPARED) -> None:
    for table, (keys, values) in tables.items():
        sql = f"select {keys}, {values} from {table} where run_id = ? order by {keys}"
        a, b = _rows(db, sql, run_a), _rows(db, sql, run_b)
        assert len(a) == len(b) > 0, (table, len(a), len(b))
        n_keys = len(keys.split(","))
        for ra, rb in zip(a, b, strict=True):
            assert ra[:n_keys] == rb[:n_keys], table
            for x, y in zip(ra[n_keys:], rb[n_keys:], strict=True):
                if isinstance(x, float):
                    assert abs(x - y) <= TOLERANCE, (table, ra, rb)
                else:
                    assert x == y, (table, ra, rb)


def test_reingested_export_gives_identical_records(study: dict[str, Path]) -> None:
    _assert_same_records(study["db"], RUN, "ext")
    runs = dict(_rows(study["db"], "select run_id, source from runs where run_id in (?, 'ext')", RUN))
    assert runs == {RUN: "trained", "ext": "external"}
    assert _rows(study["db"], "select n_scenarios from run_effects where run_id = ? limit 1", "ext")[0][0] > 0


def test_export_is_in_the_contract(study: dict[str, Path]) -> None:
    joint = pq.read_table(study["joint"])
    assert joint.column_names == [
        "scenario_id",
        "world",
        "track_id",
        "probability",
        "predicted_x",
        "predicted_y",
    ]
    assert set(pc.list_value_length(joint.column("predicted_x")).to_pylist()) == {60}
    av = joint.filter(pc.equal(joint.column("track_id"), "AV"))
    sums = av.group_by("scenario_id").aggregate([("probability", "sum")]).column("probability_sum").to_numpy()
    np.testing.assert_allclose(sums, 1.0, atol=1e-9)
    marginal = pq.read_table(study["marginal"])
    assert marginal.column_names == [
        "scenario_id",
        "track_id",
        "mode",
        "probability",
        "predicted_x",
        "predicted_y",
    ]


def _fact_counts(db: Path) -> dict[str, int]:
    con = duckdb.connect(str(db), read_only=True)
    try:
        tables = [r[0] for r in con.execute("select table_name from duckdb_tables()").fetchall()]
        return {t: con.execute(f"select count(*) from {t}").fetchall()[0][0] for t in tables}
    finally:
        con.close()


@pytest.fixture(scope="module")
def study_data(study: dict[str, Path]):
    config = load_config(study["config"], work_dir=study["work"])
    data = load_study_data(config, config.data_root, need_train=False)
    ids = [*data.plan.support_dev_ids, *data.plan.evaluation_ids]
    return config, data, ids


def _load(path: Path, study_data) -> object:
    _, data, ids = study_data
    return load_external_forecasts(path, data.scenarios, ids, list(data.strata))


def _write(table: pa.Table, path: Path) -> Path:
    pq.write_table(table, path)
    return path


def _with_column(table: pa.Table, name: str, values) -> pa.Table:
    return table.set_column(table.column_names.index(name), name, values)


def _bad_files(joint: pa.Table, data, ids) -> dict[str, tuple[pa.Table, str]]:
    """Name -> (broken table, expected message fragment)."""
    prob = joint.column("probability").to_numpy()
    x = joint.column("predicted_x").to_pylist()
    nan_x = list(x)
    nan_x[3] = [float("nan")] * 60
    short_x = list(x)
    short_x[5] = short_x[5][:59]
    is_av = pc.equal(joint.column("track_id"), "AV")
    first = ids[0]
    sc = data.scenarios[first]
    one_actor = sc.track_ids[1] if sc.n_traffic else None
    outside = sorted(set(data.strata) - set(ids))[0]
    # an AV row (always selected) 1e12 m away: a unit error, not a forecast
    far_row = int(np.flatnonzero(pc.equal(joint.column("track_id"), "AV").to_numpy(zero_copy_only=False))[0])
    far_sid, far_world = joint.column("scenario_id")[far_row], joint.column("world")[far_row]
    far_x = list(x)
    far_x[far_row] = [v + 1e12 for v in far_x[far_row]]
    return {
        "probabilities": (_with_column(joint, "probability", pa.array(prob * 1.01)), "sum to"),
        "no AV": (
            joint.filter(pc.invert(pc.and_(is_av, pc.equal(joint.column("scenario_id"), first)))),
            "AV track",
        ),
        "steps": (_with_column(joint, "predicted_x", pa.array(short_x, pa.list_(pa.float64()))), "60 steps"),
        "NaN": (_with_column(joint, "predicted_x", pa.array(nan_x, pa.list_(pa.float64()))), "NaN"),
        "duplicate": (pa.concat_tables([joint, joint.slice(0, 1)]), "duplicate"),
        "unknown id": (
            _with_column(
                joint,
                "scenario_id",
                pc.if_else(
                    pc.equal(joint.column("scenario_id"), first), "nowhere", joint.column("scenario_id")
                ),
            ),
            "absent from the AV2 root: nowhere",
        ),
        "outside study": (
            pa.concat_tables([joint, _with_column(joint.slice(0, 1), "scenario_id", pa.array([outside]))]),
            "neither the study's evaluation",
        ),
        "missing actor": (
            joint.filter(
                pc.invert(
                    pc.and_(
                        pc.equal(joint.column("track_id"), one_actor),
                        pc.equal(joint.column("scenario_id"), first),
                    )
                )
            ),
            rf"selected traffic actor\(s\) missing from the forecast .*{re.escape(str(one_actor))}",
        ),  # fmt: skip
        "five worlds": (joint.filter(pc.less(joint.column("world"), 5)), "worlds 0..5"),
        "far": (
            _with_column(joint, "predicted_x", pa.array(far_x, pa.list_(pa.float64()))),
            rf"row {far_row} \(scenario {re.escape(str(far_sid))}, track AV, world {far_world}\): "
            r"a predicted point is 1e\+12 m from the AV, beyond the plausible 1e\+05 m",
        ),
    }


def test_invalid_files_are_rejected_with_a_clear_message(
    study: dict[str, Path], study_data, tmp_path: Path
) -> None:
    _, data, ids = study_data
    joint = pq.read_table(study["joint"])
    for name, (table, message) in _bad_files(joint, data, ids).items():
        path = _write(table, tmp_path / f"{name.replace(' ', '_')}.parquet")
        with pytest.raises(ForecastFileError, match=message) as info:
            _load(path, study_data)
        assert str(path) in str(info.value), name


def test_rejected_file_writes_nothing(study: dict[str, Path], study_data, tmp_path: Path) -> None:
    _, data, ids = study_data
    table, _ = _bad_files(pq.read_table(study["joint"]), data, ids)["probabilities"]
    bad = _write(table, tmp_path / "bad.parquet")
    before = _fact_counts(study["db"])
    code = main(["evaluate", "--config", str(study["config"]), "--work-dir", str(study["work"]),
                 "--forecasts", str(bad), "--name", "rejected"])  # fmt: skip
    assert code == 2
    assert _fact_counts(study["db"]) == before


def test_a_marginal_file_far_from_the_scene_is_refused(
    study: dict[str, Path], study_data, tmp_path: Path
) -> None:
    marginal = pq.read_table(study["marginal"])
    y = marginal.column("predicted_y").to_pylist()
    y[0] = [v - 2e5 for v in y[0]]
    far = _write(
        _with_column(marginal, "predicted_y", pa.array(y, pa.list_(pa.float64()))), tmp_path / "m.parquet"
    )
    _, data, ids = study_data
    with pytest.raises(
        ForecastFileError, match=r"row 0 \(scenario .*, mode \d\): a predicted point is 2e\+05 m"
    ):
        load_external_forecasts(study["joint"], data.scenarios, ids, list(data.strata), far)


def test_another_file_under_an_existing_name_stops_naming_it_and_replace_reimports(
    study: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The worlds renumbered (world k -> 5 - k): the same scenes, other mode probabilities per index."""
    joint = pq.read_table(study["joint"])
    renumbered = _write(
        _with_column(
            joint, "world", pc.subtract(pa.scalar(5, joint.column("world").type), joint.column("world"))
        ),
        tmp_path / "renumbered.parquet",
    )
    common = ["evaluate", "--config", str(study["config"]), "--work-dir", str(study["work"]),
              "--name", "ext-changed", "--train-size", "8"]  # fmt: skip
    assert main([*common, "--forecasts", str(study["joint"])]) == 0
    sql = "select scenario_id, mode, p from mode_probs where run_id = ? order by all"
    first = _rows(study["db"], sql, "ext-changed")
    before = _fact_counts(study["db"])
    capsys.readouterr()
    assert main([*common, "--forecasts", str(renumbered)]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    digests = (
        r"\(digest [0-9a-f]{12}\.\.\. -> [0-9a-f]{12}\.\.\.; .*joint\.parquet -> .*renumbered\.parquet\)"
    )
    expected = (
        rf"pairing: run ext-changed: forecasts changed {digests}.*choose another --name, or pass --replace"
    )
    assert re.match(expected, err), err
    assert _fact_counts(study["db"]) == before
    assert main([*common, "--forecasts", str(renumbered), "--replace"]) == 0
    again = _rows(study["db"], sql, "ext-changed")
    assert sorted(again) == sorted((sid, 5 - mode, p) for sid, mode, p in first)  # the new file's records


def test_external_evaluation_leaves_the_studys_split_plan_alone(study: dict[str, Path]) -> None:
    import json

    plan = json.loads((study["work"] / "splits.json").read_text())["plan"]
    assert plan["train_ids_by_size"], "the study's splits.json lost its training sets"
    beside = json.loads((study["work"] / "results.splits.json").read_text())["plan"]
    assert beside["evaluation_ids"] == plan["evaluation_ids"] and not beside["train_ids_by_size"]


def test_unselected_actors_are_ignored_and_joint_marginals_are_the_fallback(
    study: dict[str, Path], study_data, tmp_path: Path
) -> None:
    joint = pq.read_table(study["joint"])
    stranger = _with_column(joint.slice(0, 6), "track_id", pa.array(["not-selected"] * 6))
    stranger = _with_column(stranger, "world", pa.array(range(6), pa.int32()))
    path = _write(pa.concat_tables([joint, stranger]), tmp_path / "extra.parquet")
    loaded = _load(path, study_data)
    reference = _load(study["joint"], study_data)
    assert loaded.marginal_source == "joint"
    for sid, f in reference.joint.items():
        np.testing.assert_array_equal(loaded.joint[sid].traffic_xy_m, f.traffic_xy_m)
        m = loaded.marginal[sid]
        np.testing.assert_array_equal(m.traffic_xy_m, np.asarray(f.traffic_xy_m).transpose(1, 0, 2, 3))
        np.testing.assert_array_equal(m.traffic_probs, np.tile(f.probs, (f.traffic_xy_m.shape[1], 1)))


@pytest.mark.parametrize("fixed_mode", [None, 2])
def test_view_weights_follow_the_runs_fixed_mode(
    study: dict[str, Path], study_data, fixed_mode: int | None
) -> None:
    """SQL candidate_weights equal the planner's collapse_control with the run's fixed pair."""
    config, _, _ = study_data
    name = f"ext-fixed-{fixed_mode}"
    evaluate_external(
        replace(config), study["joint"], name, fixed_mode=fixed_mode, db_path=study["db"], train_size=8
    )
    con = duckdb.connect(str(study["db"]), read_only=True)
    try:
        sid, cid = con.execute(
            "select scenario_id, candidate_id from av_mode_distances where run_id = ? limit 1", [name]
        ).fetchall()[0]
        d = np.array(
            [
                r[0]
                for r in con.execute(
                    "select distance_m from av_mode_distances "
                    "where run_id = ? and scenario_id = ? and candidate_id = ? order by mode",
                    [name, sid, cid],
                ).fetchall()
            ]
        )
        p = np.array(
            [
                r[0]
                for r in con.execute(
                    "select p from mode_probs where run_id = ? and scenario_id = ? order by mode", [name, sid]
                ).fetchall()
            ]
        )
        rows = con.execute(
            "select w.setting_id, s.tau_m, s.coupling_lambda, list(w.weight order by w.mode) "
            "from candidate_weights as w "
            "join settings as s using (setting_id) "
            "where w.run_id = ? and w.scenario_id = ? and w.candidate_id = ? "
            "and w.arm = 'control' group by all",
            [name, sid, cid],
        ).fetchall()
        stored = con.execute("select fixed_mode from run_controls where run_id = ?", [name]).fetchall()
    finally:
        con.close()
    assert stored == [(fixed_mode,)]
    assert rows
    for _, tau, lam, weights in rows:
        expected = collapse_control(p, d[None], tau, lam, fixed_mode=fixed_mode)[0]
        np.testing.assert_allclose(weights, expected, atol=1e-12)
    other = 1 if fixed_mode is None else None
    was, asked = ("none", "1") if fixed_mode is None else (str(fixed_mode), "none")
    with pytest.raises(InputChangedError, match=rf"run {name}: fixed mode changed \({was} -> {asked};"):
        evaluate_external(config, study["joint"], name, fixed_mode=other, db_path=study["db"], train_size=8)


# --- the control without a fixed pair (planner.conditioning) ---------------------------------------

_probs = st.lists(st.floats(0.01, 1.0), min_size=N_MODES, max_size=N_MODES).map(
    lambda v: np.array(v) / sum(v)
)
_dist = st.lists(st.floats(0.0, 30.0), min_size=N_MODES, max_size=N_MODES).map(np.array)


@settings(max_examples=40, deadline=None)
@given(p=_probs, d=_dist, tau=st.floats(0.3, 10.0))
def test_product_control_without_fixed_pair_ignores_the_candidate(p, d, tau) -> None:
    """Re-pairing all modes at lambda = 1 (q_ij = p_i p_j).

    This leaves the traffic weights at p for every candidate.
    """
    np.testing.assert_allclose(collapse_control(p, d[None], tau, 1.0, fixed_mode=None)[0], p, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(
    p=_probs, d=_dist, tau=st.floats(0.3, 10.0), lam=st.floats(0.0, 1.0), fixed=st.sampled_from([None, 0, 3])
)
def test_every_fixed_mode_keeps_the_joint_at_lambda_zero_and_the_default_is_mode_zero(
    p, d, tau, lam, fixed
) -> None:
    np.testing.assert_allclose(
        collapse_control(p, d[None], tau, 0.0, fixed_mode=fixed), condition_joint(p, d[None], tau), atol=1e-12
    )
    np.testing.assert_array_equal(
        collapse_control(p, d[None], tau, lam), collapse_control(p, d[None], tau, lam, fixed_mode=0)
    )
    assert np.isclose(collapse_control(p, d[None], tau, lam, fixed_mode=fixed).sum(), 1.0)


def test_marginals_of_joint_keep_the_scene_probabilities() -> None:
    rng = np.random.default_rng(0)
    joint = JointForecast(rng.normal(size=(6, 60, 2)), rng.normal(size=(6, 3, 60, 2)), np.full(6, 1 / 6))
    m = marginals_of_joint(joint)
    assert m.traffic_xy_m.shape == (3, 6, 60, 2) and m.traffic_probs.shape == (3, 6)
    np.testing.assert_array_equal(m.traffic_xy_m[1, 4], joint.traffic_xy_m[4, 1])
    with pytest.raises(ValueError, match="fixed_mode"):
        collapse_control(joint.probs, np.zeros((1, 6)), 1.0, 1.0, fixed_mode=6)


def test_joint_table_round_trips_through_the_av_frame(study_data, tmp_path: Path) -> None:
    _, data, ids = study_data
    rng = np.random.default_rng(1)
    forecasts = {}
    for sid in ids:
        a = data.scenarios[sid].n_traffic
        forecasts[sid] = JointForecast(
            rng.normal(size=(6, 60, 2)) * 5, rng.normal(size=(6, a, 60, 2)) * 5, np.full(6, 1 / 6)
        )
    table = joint_forecast_table([data.scenarios[s] for s in ids], forecasts)
    loaded = _load(_write(table, tmp_path / "j.parquet"), study_data)
    for sid, f in forecasts.items():
        np.testing.assert_allclose(loaded.joint[sid].av_xy_m, f.av_xy_m, atol=1e-9)
        np.testing.assert_allclose(loaded.joint[sid].traffic_xy_m, f.traffic_xy_m, atol=1e-9)


def test_external_forecasts_get_reactive_outcomes_for_every_candidate(study: dict[str, Path]) -> None:
    """Issue 15: outcomes are forecast-independent, so a warehouse holding external runs has them all."""
    from tests.support.reactive_checks import assert_reactive_outcomes_complete

    assert_reactive_outcomes_complete(study["db"], "synthetic_world")
