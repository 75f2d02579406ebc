"""The driver's one algorithm: requests to a forecast source, whole units of work, input addressing, failures.

No training: speed forecasts (as an external run would bring them) are written in the forecast
contract and served by a recording source that notes every request, so the tests see which scenario
lists the driver predicts together. The oracle of "identical" is every base table's rows (wall-clock
columns left out), read with DuckDB directly.
"""

from __future__ import annotations

import dataclasses
import re
import shutil
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import duckdb
import numpy as np
import pyarrow as pa
import pytest

from ingest.config import ConfigError, load_config, packaged_config
from ingest.driver import evaluate_sources
from ingest.external_forecasts import ExternalForecasts, marginals_of_joint
from ingest.forecast_export import joint_forecast_table, write_forecast_table
from ingest.forecast_sources import ForecastFiles, TrainedModels
from ingest.input_digests import InputChangedError
from ingest.study_data import StudyData, load_study_data, prepare_data
from pairing.cli import EXIT_SCENARIOS_FAILED, main
from records.forecast import JointForecast, MarginalForecast
from records.scenario import Scenario
from tests.ingest.test_executors import speed_forecast
from tests.support.warehouse_builder import SHARD_SETTING_IDS, build_warehouse, settings_by_id
from warehouse import writers
from warehouse.catalogue import RUN_FACTS

SHARD_SIZE = 3
_TIMESTAMPS = {"completed_at", "recorded_at", "applied_at"}


@dataclass
class RecordingSource:
    """Serves `inner`'s forecasts and records (kind, scenario ids) of every request."""

    inner: ForecastFiles
    loads: int = 0
    requests: list[tuple[str, tuple[str, ...]]] = field(default_factory=list)

    @property
    def run_id(self) -> str:
        return self.inner.run_id

    @property
    def fixed_mode(self) -> int | None:
        return self.inner.fixed_mode

    def control_row(self) -> pa.Table:
        return self.inner.control_row()

    def inputs(self):
        return self.inner.inputs()

    def load(self) -> RecordingSource:
        self.loads += 1
        return self

    def joint(self, scenarios: Sequence[Scenario]) -> list[JointForecast]:
        self.requests.append(("joint", tuple(sc.scenario_id for sc in scenarios)))
        return self.inner.joint(scenarios)

    def marginal(self, scenarios: Sequence[Scenario]) -> list[MarginalForecast]:
        self.requests.append(("marginal", tuple(sc.scenario_id for sc in scenarios)))
        return self.inner.marginal(scenarios)

    def run_row(self, support_threshold_m: float, config_json: str) -> pa.Table:
        return self.inner.run_row(support_threshold_m, config_json)

    @property
    def forecaster_kind(self) -> str:
        return self.inner.forecaster_kind

    def facts(self, scenario_ids: Sequence[str]) -> dict[str, pa.Table]:
        return self.inner.facts(scenario_ids)


def tiny_config_text() -> str:
    text = packaged_config("demo").read_text()
    for key, value in {"synth_train": "4", "synth_val": "18", "n_support_dev": "5", "n_evaluation": "8",
                       "shard_size": str(SHARD_SIZE), "workers": "1"}.items():  # fmt: skip
        text, n = re.subn(rf"(?m)^{key} = .*$", f"{key} = {value}", text)
        assert n == 1, key
    return text


def forecast_files(
    data: StudyData, path: Path, run_id: str = "speed", fixed_mode: int | None = 0, reverse: bool = False
) -> ForecastFiles:
    """Speed forecasts of every study scenario, written in the contract (so the source has real bytes)."""
    ids = [*data.plan.support_dev_ids, *data.plan.evaluation_ids]
    joint = {s: speed_forecast(data.scenarios[s]) for s in ids}
    if reverse:
        joint = {
            s: dataclasses.replace(f, probs=np.ascontiguousarray(f.probs[::-1])) for s, f in joint.items()
        }
    write_forecast_table(joint_forecast_table([data.scenarios[s] for s in ids], joint), path)
    forecasts = ExternalForecasts(joint, {s: marginals_of_joint(f) for s, f in joint.items()}, "joint")
    return ForecastFiles(run_id, forecasts, path, None, fixed_mode, 1, 0)


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory):
    """Config, study data, the speed forecasts as a source, and a warehouse evaluated once from it."""
    root = tmp_path_factory.mktemp("driver")
    (root / "tiny.toml").write_text(tiny_config_text())
    config = load_config(root / "tiny.toml", work_dir=root / "work")
    data = load_study_data(config, prepare_data(config), need_train=False)
    files = forecast_files(data, root / "speed.parquet")
    db = root / "first.duckdb"
    source = RecordingSource(files)
    assert evaluate_sources(config, [source], data, db) == 0
    return config, data, files, db, source


def _query(db: Path, sql: str, params: Sequence[object] = ()) -> list[tuple]:
    con = duckdb.connect(str(db), read_only=True)
    try:
        return con.execute(sql, list(params)).fetchall()
    finally:
        con.close()


def _usable(db: Path, ids: Sequence[str]) -> tuple[str, ...]:
    stored = {r[0] for r in _query(db, "select scenario_id from scenarios")}
    return tuple(s for s in ids if s in stored)


def _contents(db: Path, skip: Sequence[str] = ()) -> dict[str, list[tuple]]:
    con = duckdb.connect(str(db), read_only=True)
    try:
        out = {}
        for (name,) in con.execute("select table_name from duckdb_tables() order by 1").fetchall():
            if name in skip:
                continue
            cols = [d[0] for d in con.execute(f"select * from {name} limit 0").description]
            kept = ", ".join(c for c in cols if c not in _TIMESTAMPS)
            out[name] = sorted(con.execute(f"select {kept} from {name}").fetchall(), key=repr)
        return out
    finally:
        con.close()


def _copy(db: Path, to: Path) -> Path:
    shutil.copy(db, to)
    return to


def _lose_units(db: Path, run: str, ids: Sequence[str]) -> None:
    """What a kill before these fact units' commits leaves: none of their rows, no unit rows."""
    con = duckdb.connect(str(db))
    try:
        marts = [  # the scenario-level marts, filled in the units' transactions (warehouse.marts)
            r[0]
            for r in con.execute(
                "select table_name from duckdb_columns() where starts_with(table_name, 'mart_') "
                "and column_name = 'scenario_id'"
            ).fetchall()
        ]
        for table in (*RUN_FACTS, *marts, "failures", "ingest_units"):
            con.execute(
                f"delete from {table} where run_id = ? and list_contains(?, scenario_id)", [run, list(ids)]
            ).fetchall()
    finally:
        con.close()


# --- requests, units and resumes ------------------------------------------------------------------


def test_a_fresh_run_predicts_the_development_list_then_every_evaluation_scenario_at_once(study) -> None:
    _, data, _, db, source = study
    dev = _usable(db, data.plan.support_dev_ids)
    evaluation = _usable(db, data.plan.evaluation_ids)
    assert len(dev) > 0 and len(evaluation) > SHARD_SIZE
    assert source.loads == 1
    assert source.requests == [("joint", dev), ("joint", evaluation), ("marginal", evaluation)]
    units = _query(db, "select run_id, scenario_id, failed from ingest_units")
    planned = {*data.plan.support_dev_ids, *data.plan.evaluation_ids}
    assert {(r, s) for r, s, _ in units} == {("*", s) for s in planned} | {("speed", s) for s in evaluation}
    assert not any(failed for _, _, failed in units)
    shards = _query(db, "select shard_id, n_scenarios from ingest_shards order by completed_at")
    sizes = [len(evaluation[k : k + SHARD_SIZE]) for k in range(0, len(evaluation), SHARD_SIZE)]
    assert [n for _, n in shards] == sizes
    assert all(s.startswith("sh-") for s, _ in shards) and len({s for s, _ in shards}) == len(shards)
    inputs = dict(_query(db, "select scope || '/' || input, digest from input_digests"))
    assert {"*/scenarios", "*/planner", "*/schema", "speed/forecasts", "speed/fixed mode"} <= set(inputs)
    assert inputs["speed/fixed mode"] == "0"
    assert _query(db, "select run_id, fixed_mode from run_controls") == [("speed", 0)]


def test_a_finished_run_is_neither_loaded_nor_written_again(study, tmp_path: Path) -> None:
    config, data, files, db, _ = study
    copy = _copy(db, tmp_path / "again.duckdb")
    again = RecordingSource(files)
    assert evaluate_sources(config, [again], data, copy) == 0
    assert (again.loads, again.requests) == (0, [])
    assert _contents(copy) == _contents(db)


def test_a_resumed_run_predicts_only_its_pending_units_and_ends_identical(study, tmp_path: Path) -> None:
    """Shards 0 and 2 lost (as a kill before their commits leaves them) are rebuilt exactly.

    The stored threshold is reused, so the development scenarios are not predicted again.
    """
    config, data, files, db, _ = study
    evaluation = _usable(db, data.plan.evaluation_ids)
    lost = (*evaluation[:SHARD_SIZE], *evaluation[2 * SHARD_SIZE : 3 * SHARD_SIZE])
    copy = _copy(db, tmp_path / "resumed.duckdb")
    shard_ids = [r[0] for r in _query(copy, "select shard_id from ingest_shards order by completed_at")]
    _lose_units(copy, "speed", lost)
    con = duckdb.connect(str(copy))
    con.execute("delete from ingest_shards where list_contains(?, shard_id)", [[shard_ids[0], shard_ids[2]]])
    con.close()
    assert _contents(copy) != _contents(db)
    resumed = RecordingSource(files)
    assert evaluate_sources(config, [resumed], data, copy) == 0
    assert resumed.requests == [("joint", lost), ("marginal", lost)]
    assert _contents(copy) == _contents(db)


def test_shard_size_is_no_input_fresh_or_resumed(study, tmp_path: Path) -> None:
    """Another shard size regroups the units into other transactions and changes nothing else."""
    config, data, files, db, _ = study
    five = replace(config, evaluate=replace(config.evaluate, shard_size=5))
    fresh = tmp_path / "five.duckdb"
    evaluate_sources(five, [files], data, fresh)
    assert _contents(fresh, skip=("ingest_shards",)) == _contents(db, skip=("ingest_shards",))
    assert [r[0] for r in _query(fresh, "select n_scenarios from ingest_shards order by completed_at")][
        0
    ] == 5
    resumed = _copy(db, tmp_path / "resumed.duckdb")  # written in shards of 3, resumed in shards of 5
    evaluation = _usable(db, data.plan.evaluation_ids)
    _lose_units(resumed, "speed", evaluation[-4:])
    evaluate_sources(five, [files], data, resumed)
    assert _contents(resumed, skip=("ingest_shards",)) == _contents(db, skip=("ingest_shards",))


class _Crash(BaseException):
    """Stands in for a kill: nothing after it runs (BaseException, so no handler of the driver's eats it)."""


def _crash_at(monkeypatch: pytest.MonkeyPatch, hook: str, k: int, labels: list[str]) -> None:
    calls = {"n": 0}

    def hook_fn(label: str) -> None:
        calls["n"] += 1
        labels.append(label)
        if calls["n"] == k:
            raise _Crash(label)

    monkeypatch.setattr(writers, hook, hook_fn)


def _whole_units_only(db: Path) -> None:
    """No row of a scenario or a run fact without its unit row; no failure outside a failed unit."""
    assert _query(db, "select scenario_id from scenarios anti join ingest_units using (scenario_id) "
                      "where true") == []  # fmt: skip
    orphans = _query(
        db,
        "select distinct run_id, scenario_id from mode_probs "
        "except select run_id, scenario_id from ingest_units",
    )
    assert orphans == []
    assert _query(db, "select * from failures anti join ingest_units using (run_id, scenario_id)") == []
    runs = {r[0] for r in _query(db, "select run_id from runs")}
    digests = {r[0] for r in _query(db, "select scope from input_digests where scope <> '*'")}
    assert runs == digests


def test_a_crash_before_or_after_a_commit_leaves_whole_units_and_the_rerun_completes_it(
    study, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    config, data, files, db, _ = study
    labels: list[str] = []
    _crash_at(monkeypatch, "after_commit", 10_000, labels)
    evaluate_sources(config, [files], data, tmp_path / "count.duckdb")
    phases = [label.split(":", 1)[0] for label in labels]
    assert phases[0] == "design" and {"scenarios", "run", "facts"} <= set(phases)
    # inside a scenario batch and the run unit (before their commits), after a middle fact batch's commit
    picks = [
        ("before_commit", phases.index("scenarios") + 2),
        ("before_commit", phases.index("run") + 1),
        ("after_commit", len(phases) - 1),
    ]
    for hook, k in picks:
        target = tmp_path / f"{hook}-{k}.duckdb"
        _crash_at(monkeypatch, hook, k, [])
        with pytest.raises(_Crash):
            evaluate_sources(config, [files], data, target)
        _whole_units_only(target)
        monkeypatch.undo()
        evaluate_sources(config, [files], data, target)
        assert _contents(target) == _contents(db), (hook, k, labels[k - 1])


# --- changed inputs ---------------------------------------------------------------------------------


def test_another_forecast_file_under_the_same_run_is_refused_and_replace_redoes_the_run(
    study, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config, data, files, db, _ = study
    copy = _copy(db, tmp_path / "changed.duckdb")
    other = forecast_files(data, tmp_path / "reversed.parquet", reverse=True)
    pattern = (
        r"run speed: forecasts changed \(digest [0-9a-f]{12}\.\.\. -> [0-9a-f]{12}\.\.\.; "
        r".*speed\.parquet -> .*reversed\.parquet\).*choose another --name, or pass --replace"
    )
    with pytest.raises(InputChangedError, match=pattern):
        evaluate_sources(config, [other], data, copy)
    no_pair = dataclasses.replace(files, fixed_mode=None)
    with pytest.raises(InputChangedError, match=r"run speed: fixed mode changed \(0 -> none;"):
        evaluate_sources(config, [no_pair], data, copy)
    assert _contents(copy) == _contents(db)  # refused before anything was written
    capsys.readouterr()
    evaluate_sources(config, [other], data, copy, replace=True)
    assert "run speed: deleted its" in capsys.readouterr().out
    fresh = tmp_path / "fresh.duckdb"
    evaluate_sources(config, [other], data, fresh)
    assert _contents(copy) == _contents(fresh)  # replace = the run evaluated afresh on the new file


def test_another_scenario_set_in_the_same_warehouse_is_refused_before_anything_is_written(
    study, tmp_path: Path
) -> None:
    """A second root whose evaluation scenarios differ cannot leave scenarios without run facts."""
    config, data, _, db, _ = study
    root = tmp_path / "other"
    shutil.copytree(Path(data.root) / "val", root / "val")
    shutil.rmtree(root / "val" / data.plan.evaluation_ids[0])
    other = load_study_data(config, root, need_train=False)
    assert set(other.plan.evaluation_ids) != set(data.plan.evaluation_ids)
    copy = _copy(db, tmp_path / "second_root.duckdb")
    source = forecast_files(other, tmp_path / "other.parquet")
    with pytest.raises(
        InputChangedError, match=r"was evaluated on other inputs: scenarios changed .*another --db"
    ):
        evaluate_sources(config, [source], other, copy)
    assert _contents(copy) == _contents(db)


def test_a_changed_checkpoint_is_named_with_both_digests(study, tmp_path: Path) -> None:
    config, data, _, db, _ = study
    run = TrainedModels(config, "n8-s17")
    joint = config.checkpoint_path(run.run_id, "joint")
    joint.parent.mkdir(parents=True, exist_ok=True)
    joint.write_bytes(b"weights before")
    config.checkpoint_path(run.run_id, "marginal").write_bytes(b"marginal weights")
    copy = _copy(db, tmp_path / "trained.duckdb")
    con = duckdb.connect(str(copy))  # the run's inputs as an evaluation records them
    study_wide = "select ?, input, digest, detail from input_digests where scope = '*'"
    con.execute(f"insert into input_digests {study_wide}", [run.run_id])
    rows = [(run.run_id, i.name, i.digest, i.detail) for i in run.inputs()]
    con.executemany("insert into input_digests values (?, ?, ?, ?)", rows)
    con.close()
    before = _contents(copy)
    joint.write_bytes(b"weights after")
    with pytest.raises(InputChangedError) as info:
        evaluate_sources(config, [run], data, copy)
    message = str(info.value)
    digests = r"\(digest [0-9a-f]{12}\.\.\. -> [0-9a-f]{12}\.\.\.; .*joint\.pt\)"
    assert re.search(rf"run n8-s17: joint checkpoint changed {digests}", message), message
    assert "marginal checkpoint" not in message and "pass --replace" in message and "another --db" in message
    assert _contents(copy) == before


def test_records_without_input_digests_are_refused(study, tmp_path: Path) -> None:
    config, data, files, _, _ = study
    old = build_warehouse(tmp_path / "old.duckdb", train_sizes=(1000,), runs_per_size=1, n_scenarios=2,
                          settings=settings_by_id(SHARD_SETTING_IDS))  # fmt: skip
    before = _contents(old)
    with pytest.raises(InputChangedError, match="without input digests.*evaluate into a new --db"):
        evaluate_sources(config, [files], data, old)
    assert _contents(old) == before


# --- failures ----------------------------------------------------------------------------------------


def test_a_scenario_that_fails_late_contributes_no_facts(study, tmp_path: Path) -> None:
    """No future step: the planner's records are made, the metrics fail; none of its rows may stay."""
    config, data, files, db, _ = study
    victim = _usable(db, data.plan.evaluation_ids)[0]
    sc = data.scenarios[victim]
    blind = dataclasses.replace(sc, future_valid=np.zeros_like(sc.future_valid))
    late = dataclasses.replace(data, scenarios={**data.scenarios, victim: blind})
    target = tmp_path / "late.duckdb"
    assert evaluate_sources(config, [files], late, target) == 1
    assert _query(target, "select run_id, scenario_id, stage from failures") == [("speed", victim, "planner")]
    assert "no agent has a valid future step" in _query(target, "select reason from failures")[0][0]
    for table in (*RUN_FACTS, "route_contrasts", "scenario_effects"):
        assert _query(target, f"select count(*) from {table} where scenario_id = ?", [victim]) == [(0,)], (
            table
        )
    n_eval = len(_usable(db, data.plan.evaluation_ids))
    assert {r[0] for r in _query(target, "select n_scenarios from run_effects")} == {n_eval - 1}
    assert _query(target, "select failed from ingest_units where run_id = 'speed' and scenario_id = ?",
                  [victim]) == [(True,)]  # fmt: skip
    _whole_units_only(target)


@pytest.fixture(scope="module")
def broken_root(study, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, str]]:
    """A copy of the val folder with a truncated parquet and a missing map: (root, id -> broken file)."""
    _, data, _, _, _ = study
    root = tmp_path_factory.mktemp("broken")
    for partition in ("train", "val"):
        shutil.copytree(Path(data.root) / partition, root / partition)
    truncated, no_map = sorted(d.name for d in (root / "val").iterdir())[:2]
    parquet = root / "val" / truncated / f"scenario_{truncated}.parquet"
    parquet.write_bytes(parquet.read_bytes()[:200])
    (root / "val" / no_map / f"log_map_archive_{no_map}.json").unlink()
    return root, {truncated: parquet.name, no_map: f"log_map_archive_{no_map}.json"}


def test_unreadable_scenarios_are_recorded_failures_and_the_run_goes_on(
    study, broken_root, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config, _, _, _, _ = study
    root, broken = broken_root
    with pytest.warns(UserWarning, match="2 scenario\\(s\\) of .* cannot be read"):
        data = load_study_data(config, root, need_train=False)
    assert set(data.unreadable) == set(broken)
    forecasts = forecast_files(data, tmp_path / "speed.parquet").joint_path
    db = tmp_path / "broken.duckdb"
    argv = ["evaluate", "--config", str(config.source_path), "--work-dir", str(config.work_dir),
            "--av2-root", str(root), "--forecasts", str(forecasts), "--name", "speed", "--train-size", "1",
            "--db", str(db)]  # fmt: skip
    capsys.readouterr()
    assert main(argv) == EXIT_SCENARIOS_FAILED
    n_total = len(data.plan.support_dev_ids) + len(data.plan.evaluation_ids) + 2
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last == f"2 of {n_total} scenario(s) failed; see the `failures` table of {db}"
    rows = _query(db, "select run_id, scenario_id, stage, reason from failures order by scenario_id")
    assert [(r, s, st) for r, s, st, _ in rows] == [("*", s, "read") for s in sorted(broken)]
    for _, sid, _, reason in rows:
        assert broken[sid] in reason, reason  # the reason names the file
    assert _query(
        db, "select count(*) from scenarios where list_contains(?, scenario_id)", [list(broken)]
    ) == [(0,)]
    assert _query(db, "select count(distinct scenario_id) from mode_probs")[0][0] == len(
        data.plan.evaluation_ids
    )
    _whole_units_only(db)
    before = _contents(db)
    assert main(argv) == EXIT_SCENARIOS_FAILED  # a rerun says the same and adds nothing
    assert _contents(db) == before
    assert (db.parent / "broken.splits.json").is_file()


def test_a_trained_source_refuses_a_malformed_run_id_before_anything_is_written(study) -> None:
    config = study[0]
    with pytest.raises(ConfigError, match="n<train_size>-s<seed>"):
        TrainedModels(config, "model-7")
    assert TrainedModels(config, "n8-s17").control_row() is None
