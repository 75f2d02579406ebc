"""The evaluation driver: forecasts, support threshold and planner records of every run, into the warehouse.

One algorithm (`evaluate_sources`) for every run, whatever its forecasts come from
(`ingest.forecast_sources`: trained checkpoints or external files); `evaluate_runs` and
`evaluate_external` only build the sources. Only this process writes the warehouse; per-shard
planning runs on an executor.

Crash safety and input addressing (README "Resuming and changed inputs"):

- The unit of commit is whole: the study design with the warehouse's input digests; a batch of
  scenario units (each scenario's scenarios / routes / candidates / recorded_outcomes /
  map_geometry / candidate_paths rows, or its failure, with its `ingest_units` row); a run's
  `runs` / `run_controls` rows with its input digests; a batch of one run's fact units (facts,
  failures, `ingest_units` rows and the `ingest_shards` log row). Each is one transaction
  (`warehouse.writers.write_unit`), so a kill at any instant leaves whole units and a rerun does
  exactly the units that have no `ingest_units` row.
- A unit is known by its scenario (and run) and its input digest (`ingest.input_digests`), never by
  its position; shard size only groups units into transactions.
- Before anything is written, the warehouse's recorded inputs are compared with this evaluation's:
  another scenario set, planner or schema is refused (a warehouse holds one), a run whose checkpoint
  or forecast file changed is refused unless `replace` deletes its records first.
- A scenario that cannot be read, or fails at any stage, is a recorded failure with no rows of its
  unit; the evaluation goes on and says at the end how many failed.
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TypeVar

import duckdb
from tqdm import tqdm

from ingest.arrow_records import run_data_source_row
from ingest.config import StudyConfig
from ingest.evaluate import (
    ScenarioTask,
    ShardResult,
    run_fact_shard,
    scenario_dimension_shard,
    support_statistics,
)
from ingest.executors import Executor, LocalExecutor
from ingest.external_forecasts import load_external_forecasts
from ingest.forecast_sources import ForecastFiles, ForecastSource, TrainedModels, forecaster_row
from ingest.input_digests import (
    InputChangedError,
    RunInputs,
    StudyInputs,
    changed_inputs,
    combine,
    planner_input,
    study_inputs,
)
from ingest.study_data import StudyData, load_study_data, plan_path_beside, prepare_data
from ingest.study_design import write_study_design
from planner.settings import study_settings
from planner.support import calibrate_support_threshold
from records.choices import SplitRole
from records.forecast import CONSTANT_VELOCITY_MODE, N_MODES
from scenarios.splits import list_scenario_dirs
from warehouse.catalogue import SCENARIO_DIMENSIONS
from warehouse.connection import check_warehouse, connect
from warehouse.errors import WarehouseError
from warehouse.writers import (
    SCENARIO_SCOPE,
    Unit,
    delete_run,
    stored_input_digests,
    transaction,
    unit_digests,
    write_dimension,
    write_input_digests,
    write_run_row,
    write_unit,
)

T = TypeVar("T")
READ_STAGE = "read"  # failures.stage of a scenario that could not be read or failed validation
# Execution knobs that change no record; left out of `runs.config_json` so no table depends on them.
_EXECUTION_ONLY = ("workers", "shard_size")


def _chunks(items: Sequence[T], size: int) -> Iterator[Sequence[T]]:
    for k in range(0, len(items), size):
        yield items[k : k + size]


def _label(phase: str, ids: Sequence[str]) -> str:
    return f"{phase}:{ids[0]}+{len(ids)}"


def _shard_id(units: Sequence[Unit]) -> str:
    """The `ingest_shards` id of a batch of fact units: a digest of its units, not a position."""
    return "sh-" + combine(*(f"{u.scenario_id}={u.input_digest}" for u in units))[:16]


def _units(ids: Sequence[str], digests: dict[str, str], result: ShardResult) -> list[Unit]:
    reasons: dict[str, list[tuple[str, str]]] = {}
    for scenario_id, stage, reason in result.failures:
        reasons.setdefault(scenario_id, []).append((stage, reason))
    return [Unit(sid, digests[sid], tuple(reasons.get(sid, ()))) for sid in ids]


def _scenario_task(data: StudyData, sid: str, role: SplitRole, joint=None, marginal=None) -> ScenarioTask:
    return ScenarioTask(
        data.scenarios[sid], role, data.strata[sid], data.source_paths[sid], joint, marginal, data.root
    )


def _planned(data: StudyData) -> list[tuple[str, SplitRole]]:
    roles: list[tuple[str, SplitRole]] = [(sid, "support_dev") for sid in data.plan.support_dev_ids]
    return roles + [(sid, "evaluation") for sid in data.plan.evaluation_ids]


def _study_inputs(config: StudyConfig, data: StudyData) -> StudyInputs:
    return study_inputs(
        {"support_dev": data.plan.support_dev_ids, "evaluation": data.plan.evaluation_ids},
        data.source_paths,
        {sid: folder for sid, (folder, _) in data.unreadable.items()},
        data.root or "the study data",
        planner_input(study_settings(), config.planner),
    )


# --- checks before anything is written ---------------------------------------------------------


def _count(con: duckdb.DuckDBPyConnection, sql: str, params: Sequence[object] = ()) -> int:
    return int(con.execute(sql, list(params)).fetchall()[0][0])


def _check_study(con: duckdb.DuckDBPyConnection, db_path: Path, study: StudyInputs) -> None:
    """Refuse a warehouse whose scenario set, planner or schema differ, or whose inputs are unknown."""
    stored = stored_input_digests(con, SCENARIO_SCOPE)
    if not stored:
        n = _count(con, "select (select count(*) from scenarios) + (select count(*) from runs)")
        if n:
            raise InputChangedError(
                f"warehouse {db_path} holds records without input digests (written by a pairing-study "
                "before schema version 6, or not by `pairing evaluate`), so this evaluation cannot tell "
                "whether its inputs are the same: evaluate into a new --db (the analysis still reads "
                "this one)"
            )
        return
    changes = changed_inputs(stored, study.inputs)
    if not changes:
        return
    done = unit_digests(con, SCENARIO_SCOPE)
    gone = sorted(s for s in done if s not in study.unit_digests)
    changed = sorted(
        s for s, (d, _) in done.items() if s in study.unit_digests and study.unit_digests[s] != d
    )
    notes = []
    if gone:
        notes.append(f"{len(gone)} recorded scenario(s) are not in this evaluation (first {gone[0]})")
    if changed:
        notes.append(f"{len(changed)} changed files, role or design (first {changed[0]})")
    raise InputChangedError(
        f"warehouse {db_path} was evaluated on other inputs: {'; '.join(changes)}"
        + (f" ({'; '.join(notes)})" if notes else "")
        + ". Every run of a warehouse shares its scenarios, planner and schema: evaluate into another --db"
    )


def _check_run(con: duckdb.DuckDBPyConnection, db_path: Path, run: RunInputs) -> None:
    """Refuse a run whose recorded inputs differ from this evaluation's, naming what changed."""
    stored = stored_input_digests(con, run.run_id)
    choices = (
        f"choose another --name, or pass --replace to delete run {run.run_id}'s records (in one "
        "transaction) and evaluate it again"
        if run.source == "external"
        else f"pass --replace to delete run {run.run_id}'s records (in one transaction) and evaluate it "
        "again, or evaluate into another --db"
    )
    if not stored:  # a new run, or one whose replacement was interrupted (no records left but `runs`)
        return
    changes = changed_inputs(stored, run.inputs)
    if changes:
        raise InputChangedError(
            f"run {run.run_id}: {'; '.join(changes)}. Its records in {db_path} were computed from the "
            f"recorded inputs; {choices}"
        )


def _has_records(con: duckdb.DuckDBPyConnection, run_id: str) -> bool:
    return bool(
        _count(con, "select count(*) from runs where run_id = ?", [run_id])
        + _count(con, "select count(*) from ingest_units where run_id = ?", [run_id])
        + _count(con, "select count(*) from failures where run_id = ?", [run_id])
    )


# --- the units of work ---------------------------------------------------------------------------


def _write_design(con: duckdb.DuckDBPyConnection, config: StudyConfig, study: StudyInputs) -> None:
    """Settings, planner config and the warehouse's input digests: one transaction."""
    with transaction(con, "design"):
        write_study_design(con, study_settings(), config.planner)
        write_input_digests(con, SCENARIO_SCOPE, [(i.name, i.digest, i.detail) for i in study.inputs])


def _write_scenario_units(
    con: duckdb.DuckDBPyConnection,
    executor: Executor,
    config: StudyConfig,
    data: StudyData,
    study: StudyInputs,
) -> None:
    """Every scenario unit not yet done: unreadable ones as failures, the rest through the executor."""
    done = unit_digests(con, SCENARIO_SCOPE)
    unreadable = [sid for sid in data.unreadable if sid not in done]
    if unreadable:
        units = [Unit(s, study.unit_digests[s], ((READ_STAGE, data.unreadable[s][1]),)) for s in unreadable]
        write_unit(con, SCENARIO_SCOPE, units, {}, label=_label("scenarios", unreadable))
    todo = [(sid, role) for sid, role in _planned(data) if sid not in done]
    chunks = list(_chunks(todo, max(1, config.evaluate.shard_size)))
    args = [([_scenario_task(data, s, r) for s, r in chunk], config.planner) for chunk in chunks]
    results = executor.map(scenario_dimension_shard, args)
    for chunk, result in tqdm(
        zip(chunks, results, strict=True), total=len(args), desc="scenarios", unit="shard"
    ):
        unknown = sorted(set(result.tables) - set(SCENARIO_DIMENSIONS))
        if unknown:
            raise WarehouseError(f"scenario shard returned tables {unknown}, which are no scenario dimension")
        ids = [sid for sid, _ in chunk]
        write_unit(
            con,
            SCENARIO_SCOPE,
            _units(ids, study.unit_digests, result),
            result.tables,
            label=_label("scenarios", ids),
        )


def _usable(con: duckdb.DuckDBPyConnection, ids: Sequence[str]) -> list[str]:
    """The scenarios of `ids` whose scenario unit is done and did not fail, in order."""
    done = unit_digests(con, SCENARIO_SCOPE)
    return [s for s in ids if s in done and not done[s][1]]


def _stored_threshold(con: duckdb.DuckDBPyConnection, run_id: str) -> float | None:
    rows = con.execute("select support_threshold_m from runs where run_id = ?", [run_id]).fetchall()
    return float(rows[0][0]) if rows else None


def _evaluate_source(
    con: duckdb.DuckDBPyConnection,
    executor: Executor,
    config: StudyConfig,
    data: StudyData,
    study: StudyInputs,
    source: ForecastSource,
    run: RunInputs,
    dev_ids: Sequence[str],
    eval_ids: Sequence[str],
) -> None:
    """One run: its `runs` unit unless recorded, then its pending fact units, a transaction per shard.

    The support threshold is calibrated on the development scenarios when the `runs` unit is written.

    Forecasts are asked for once for the development scenarios (only while the run's row is not
    recorded; a resumed run reads its stored threshold) and once for every pending evaluation
    scenario in one list.
    """
    run_id = source.run_id
    digests = {sid: run.fact_digest(study.unit_digests[sid]) for sid in eval_ids}
    done = unit_digests(con, run_id)
    stale = sorted(s for s, (d, _) in done.items() if s in digests and digests[s] != d)
    if stale:  # the run's input digests matched, so only a broken warehouse gets here
        raise InputChangedError(
            f"run {run_id}: {len(stale)} fact unit(s) recorded with other inputs (first {stale[0]})"
        )
    pending = [s for s in eval_ids if s not in done]
    # The run unit is done when its input digests are recorded (a replaced run keeps a stale row).
    threshold = _stored_threshold(con, run_id) if stored_input_digests(con, run_id) else None
    if threshold is not None and not pending:
        return
    forecaster = source.load()
    if threshold is None:
        dev_joint = forecaster.joint([data.scenarios[s] for s in dev_ids])
        stats = support_statistics(
            [_scenario_task(data, s, "support_dev", j) for s, j in zip(dev_ids, dev_joint, strict=True)],
            config.planner,
        )
        threshold = calibrate_support_threshold(stats, coverage=config.planner.support_coverage)
        with transaction(con, f"run:{run_id}"):
            write_run_row(con, forecaster.run_row(threshold, _config_json(config)))
            data_source = config.source_of(Path(data.root))  # 'av2', 'synthetic' or 'external'
            write_dimension(con, "run_data_sources", run_data_source_row(run_id, data_source))
            forecasters = forecaster_row(source, config, data_source, Path(data.root))
            write_dimension(con, "run_forecasters", forecasters)
            control = source.control_row()
            if control is not None:
                write_dimension(con, "run_controls", control)
            write_input_digests(con, run_id, [(i.name, i.digest, i.detail) for i in run.inputs])
    if not pending:
        return
    scenarios = [data.scenarios[s] for s in pending]
    joint = dict(zip(pending, forecaster.joint(scenarios), strict=True))
    marginal = dict(zip(pending, forecaster.marginal(scenarios), strict=True))
    chunks = list(_chunks(pending, max(1, config.evaluate.shard_size)))
    settings = study_settings()
    args = [
        (
            run_id,
            [_scenario_task(data, s, "evaluation", joint[s], marginal[s]) for s in chunk],
            threshold,
            settings,
            config.planner,
            source.fixed_mode,
        )
        for chunk in chunks
    ]
    results = executor.map(run_fact_shard, args)
    for chunk, result in tqdm(
        zip(chunks, results, strict=True), total=len(args), desc=run_id, unit="shard", leave=False
    ):
        units = _units(chunk, digests, result)
        own_facts = forecaster.facts([u.scenario_id for u in units if not u.failed])
        write_unit(
            con,
            run_id,
            units,
            {**result.tables, **own_facts},
            label=_label(f"facts:{run_id}", chunk),
            shard_id=_shard_id(units),
        )


@dataclass(frozen=True)
class EvaluationSummary:
    """How an evaluation ended: scenarios of its plan (and unreadable ones), how many failed."""

    n_scenarios: int
    n_failed: int
    db_path: Path

    def line(self) -> str:
        """The command's last line."""
        if not self.n_failed:
            return f"{self.n_scenarios} scenario(s) evaluated into {self.db_path}; none failed"
        return (
            f"{self.n_failed} of {self.n_scenarios} scenario(s) failed; see the `failures` table of "
            f"{self.db_path}"
        )


def _summary(
    con: duckdb.DuckDBPyConnection,
    db_path: Path,
    data: StudyData,
    runs: Sequence[RunInputs],
    eval_ids: Sequence[str],
) -> EvaluationSummary:
    """Distinct scenarios of this evaluation with a failed unit: reading, dimensions or any run's facts."""
    ids = [sid for sid, _ in _planned(data)] + list(data.unreadable)
    scenario_units = unit_digests(con, SCENARIO_SCOPE)
    failed = {s for s in ids if scenario_units.get(s, ("", False))[1]}
    wanted = set(eval_ids)
    for run in runs:
        failed |= {s for s, (_, f) in unit_digests(con, run.run_id).items() if f and s in wanted}
    return EvaluationSummary(len(ids), len(failed), db_path)


def evaluate_sources(
    config: StudyConfig,
    sources: Sequence[ForecastSource],
    data: StudyData,
    db_path: Path,
    executor: Executor | None = None,
    *,
    replace: bool = False,
) -> int:
    """Evaluate every run of `sources` into the warehouse at `db_path`; returns the scenarios that failed.

    The one algorithm for own and external forecasts (see the module docstring): digest the inputs,
    refuse a warehouse or run whose recorded inputs differ (with `replace`, the runs of `sources`
    are deleted first, each in one transaction, and evaluated again), write the study design, the
    scenario units not yet done, then per run its `runs` unit and its pending fact units. Running
    it twice adds nothing; killing and rerunning gives the same tables. Per-shard work runs on
    `executor` (default: a local process pool of `config.evaluate.workers`); only this process
    writes. The last line printed says how many scenarios failed (`failures` has each reason).
    """
    db_path = Path(db_path)
    study = _study_inputs(config, data)
    runs = [study.run_inputs(source.run_id, source.inputs()) for source in sources]
    con = connect(db_path)
    own = executor is None
    executor = executor or LocalExecutor(max(1, config.evaluate.workers))
    try:
        _check_study(con, db_path, study)
        for run in runs:
            if not replace:
                _check_run(con, db_path, run)
        if replace:
            for run in runs:
                if _has_records(con, run.run_id):
                    deleted = delete_run(con, run.run_id)
                    n = sum(deleted.values())
                    print(f"run {run.run_id}: deleted its {n} record(s) to evaluate it again")
        _write_design(con, config, study)
        _write_scenario_units(con, executor, config, data, study)
        dev_ids = _usable(con, data.plan.support_dev_ids)
        eval_ids = _usable(con, data.plan.evaluation_ids)
        for source, run in tqdm(list(zip(sources, runs, strict=True)), desc="evaluating runs", unit="run"):
            _evaluate_source(con, executor, config, data, study, source, run, dev_ids, eval_ids)
        summary = _summary(con, db_path, data, runs, eval_ids)
    finally:
        if own:
            executor.close()
        con.close()
    print(summary.line())
    return summary.n_failed


def evaluate_runs(
    config: StudyConfig,
    db_path: Path | None = None,
    run_ids: Sequence[str] | None = None,
    av2_root: Path | None = None,
    data: StudyData | None = None,
    executor: Executor | None = None,
    *,
    replace: bool = False,
) -> int:
    """Evaluate trained runs (default: every run of the config) into the warehouse; returns failures.

    See `evaluate_sources`; `data` defaults to the study's data (from `av2_root` when given; its
    split plan is then written beside the warehouse, `<db stem>.splits.json`, and the study's
    `splits.json` is left alone).
    """
    db_path = Path(db_path or config.db_path)
    check_warehouse(db_path)  # a foreign, locked or read-only --db is refused before any data is loaded
    if data is None:
        if av2_root is None:
            data = load_study_data(config, prepare_data(config))
        else:
            data = load_study_data(
                config, Path(av2_root), need_train=False, plan_path=plan_path_beside(db_path)
            )
    sources = [TrainedModels(config, run) for run in (run_ids or config.run_ids)]
    return evaluate_sources(config, sources, data, db_path, executor, replace=replace)


# External runs are recorded with this training size unless told otherwise: the AV2 motion-forecasting
# training split, which is what a model from the AV2 challenge saw (`runs.train_size` must be > 0).
EXTERNAL_TRAIN_SIZE = 199_908


def evaluate_external(
    config: StudyConfig,
    forecasts_path: Path,
    name: str,
    marginal_path: Path | None = None,
    fixed_mode: int | None = CONSTANT_VELOCITY_MODE,
    db_path: Path | None = None,
    av2_root: Path | None = None,
    executor: Executor | None = None,
    train_size: int = EXTERNAL_TRAIN_SIZE,
    seed: int = 0,
    *,
    replace: bool = False,
) -> int:
    """Evaluate forecasts from a Parquet file (docs/forecast_contract.md) as run `name`; returns failures.

    The file is read and validated whole before the warehouse is opened, so a rejected file
    (`ForecastFileError`) writes nothing. The run gets `runs.source = 'external'` and the control's
    fixed pair `fixed_mode` in `run_controls` (None: all six modes re-paired). Resumable like
    `evaluate_runs` (see `evaluate_sources`); the same `name` with another file, fixed pair,
    training size or seed is refused unless `replace`. The split plan (evaluation roles only) is
    written beside the warehouse.
    """
    if not name or name.strip() != name or name == SCENARIO_SCOPE:
        raise ValueError(f"run name {name!r} must be non-empty, not '*', without surrounding spaces")
    if fixed_mode is not None and not 0 <= fixed_mode < N_MODES:
        raise ValueError(f"fixed mode must be None or in 0..{N_MODES - 1}, got {fixed_mode}")
    if train_size <= 0:
        raise ValueError(f"train_size must be > 0 (runs.train_size), got {train_size}")
    db_path = Path(db_path or config.db_path)
    check_warehouse(db_path)
    root = Path(av2_root) if av2_root else prepare_data(config)
    data = load_study_data(config, root, need_train=False, plan_path=plan_path_beside(db_path))
    study_ids = [*data.plan.support_dev_ids, *data.plan.evaluation_ids]
    root_ids = [*data.strata, *data.unreadable, *(d.name for d in list_scenario_dirs(root, "train"))]
    forecasts = load_external_forecasts(
        forecasts_path, data.scenarios, study_ids, root_ids, marginal_path, ignored_ids=list(data.unreadable)
    )
    source = ForecastFiles(
        run_id=name,
        forecasts=forecasts,
        joint_path=Path(forecasts_path),
        marginal_path=Path(marginal_path) if marginal_path else None,
        fixed_mode=fixed_mode,
        train_size=train_size,
        seed=seed,
    )
    return evaluate_sources(config, [source], data, db_path, executor, replace=replace)


def _config_json(config: StudyConfig) -> str:
    """The run's study configuration for provenance, less the knobs that change no record."""
    values = asdict(config)
    for knob in _EXECUTION_ONLY:
        values["evaluate"].pop(knob, None)
    return json.dumps(values, default=str, sort_keys=True)
