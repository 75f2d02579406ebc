"""The whole study, step by step, each step skipping what is already done.

data (an AV2 root or the synthetic world) -> split plan -> training of every run -> evaluation into
the warehouse -> tables -> figures. Only this module and the CLI wire the stages together.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

from tqdm import tqdm

from ingest.evaluate import (
    ScenarioTask,
    ShardResult,
    run_fact_shard,
    scenario_dimension_shard,
    support_statistics,
)
from ingest.scenario import Scenario
from ingest.scenario_cache import load_scenarios
from ingest.splits import SplitPlan, check_disjoint, list_scenario_dirs, plan_splits
from ingest.strata import classify_stratum
from pairing.config import StudyConfig, parse_run_id, run_id

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class StudyData:
    """The split plan and the parsed scenarios each role needs, keyed by scenario id."""

    plan: SplitPlan
    scenarios: dict[str, Scenario]
    strata: dict[str, str]
    source_paths: dict[str, str]


def prepare_data(config: StudyConfig) -> Path:
    """The AV2 root to use: the configured one, else the synthetic world (written once)."""
    if config.data.av2_root:
        root = config.data_root
        if not root.is_dir():
            raise FileNotFoundError(f"AV2 root {root} does not exist")
        return root
    from ingest.synth.world import write_synthetic_world

    root = config.data_root
    write_synthetic_world(
        root, n_train=config.data.synth_train, n_val=config.data.synth_val, seed=config.data.synth_seed,
        coupling=config.data.synth_coupling, workers=config.evaluate.workers,
    )
    return root


def _load(dirs: Sequence[Path], config: StudyConfig) -> dict[str, tuple[Scenario, Path]]:
    scenarios = load_scenarios(dirs, cache_dir=config.work_dir / "cache", workers=config.evaluate.workers)
    return {sc.scenario_id: (sc, d) for sc, d in zip(scenarios, dirs, strict=True)}


def load_study_data(config: StudyConfig, root: Path, need_train: bool = True) -> StudyData:
    """Plan the splits by identifier and load every scenario a role needs (cached)."""
    train_dirs = list_scenario_dirs(root, "train") if need_train else []
    val_dirs = list_scenario_dirs(root, "val")
    if not val_dirs:
        raise FileNotFoundError(f"{root}: no scenario folders under val/")
    val = _load(val_dirs, config)
    strata = {sid: classify_stratum(sc).value for sid, (sc, _) in val.items()}
    plan = plan_splits(
        train_ids=[d.name for d in train_dirs],
        val_ids_with_strata={sid: classify_stratum(sc) for sid, (sc, _) in val.items()},
        train_sizes=config.splits.train_sizes if need_train else (),
        n_checkpoint_val=config.splits.n_checkpoint_val if need_train else 0,
        n_support_dev=config.splits.n_support_dev,
        n_evaluation=config.splits.n_evaluation,
        seed=config.splits.split_seed,
    )
    report = check_disjoint(plan)
    needed_train = set(plan.checkpoint_val_ids)
    for ids in plan.train_ids_by_size.values():
        needed_train.update(ids)
    train = _load([d for d in train_dirs if d.name in needed_train], config) if needed_train else {}
    scenarios = {sid: sc for sid, (sc, _) in {**val, **train}.items()}
    paths = {sid: str(d) for sid, (_, d) in {**val, **train}.items()}
    config.work_dir.mkdir(parents=True, exist_ok=True)
    (config.work_dir / "splits.json").write_text(
        json.dumps({"disjointness": report, "plan": _plan_json(plan)}, indent=1, default=str)
    )
    return StudyData(plan, scenarios, strata, paths)


def _plan_json(plan: SplitPlan) -> dict:
    out = asdict(plan)
    out["train_ids_by_size"] = {str(k): list(v) for k, v in plan.train_ids_by_size.items()}
    return out


# --- training -------------------------------------------------------------------------------------


def _train_job(args: tuple) -> str:
    from models.training import train_run

    config, kind, size, seed, train, val, path, progress = args
    train_run(config, train, val, kind, seed, path, progress=progress)
    return f"{run_id(size, seed)}/{kind}"


def train_runs(
    config: StudyConfig,
    data: StudyData | None = None,
    train_sizes: Sequence[int] | None = None,
    seeds: Sequence[int] | None = None,
) -> None:
    """Train the joint and marginal model of every requested run; finished runs return at once.

    Jobs run side by side, one torch thread each (measured faster than one job on two threads).
    """
    data = data or load_study_data(config, prepare_data(config))
    sizes = list(train_sizes or config.splits.train_sizes)
    jobs = []
    val = [data.scenarios[i] for i in data.plan.checkpoint_val_ids]
    for size in sizes:
        if size not in data.plan.train_ids_by_size:
            raise ValueError(f"training size {size} is not in the config's train_sizes")
        train = [data.scenarios[i] for i in data.plan.train_ids_by_size[size]]
        for seed in seeds or config.seeds:
            for kind in ("joint", "marginal"):
                jobs.append((config.train, kind, size, seed, train, val, config.checkpoint_path(run_id(size, seed), kind)))
    workers = max(1, min(config.evaluate.workers, len(jobs)))
    if workers == 1:
        for job in tqdm(jobs, desc="training runs", unit="model"):
            _train_job((*job, True))
        return
    with ProcessPoolExecutor(workers) as pool:
        for _ in tqdm(pool.map(_train_job, [(*j, False) for j in jobs]), total=len(jobs), desc="training runs", unit="model"):
            pass


# --- evaluation -----------------------------------------------------------------------------------


def _chunks(ids: Sequence[str], size: int) -> Iterator[tuple[int, Sequence[str]]]:
    for k in range(0, len(ids), size):
        yield k // size, ids[k : k + size]


def _pool(workers: int) -> ProcessPoolExecutor | None:
    return ProcessPoolExecutor(workers) if workers > 1 else None


def _map(pool: ProcessPoolExecutor | None, fn, args_list: list[tuple]) -> Iterator[ShardResult]:
    if pool is None:
        return (fn(*a) for a in args_list)
    return pool.map(fn, *zip(*args_list, strict=True)) if args_list else iter(())


def _write_failures(con, run: str | None, result: ShardResult) -> int:
    from warehouse.writers import record_failure

    for scenario_id, stage, reason in result.failures:
        record_failure(con, run or "*", scenario_id, stage, reason)
    return len(result.failures)


def evaluate_runs(
    config: StudyConfig,
    db_path: Path | None = None,
    run_ids: Sequence[str] | None = None,
    av2_root: Path | None = None,
    data: StudyData | None = None,
) -> int:
    """Evaluate trained runs into the warehouse; returns the number of scenarios that failed.

    Transactional and resumable: each shard of scenarios is written in one transaction and recorded
    in `ingest_shards`; shards already there are skipped, so killing and rerunning gives the same
    tables and running twice adds nothing.
    """
    from ingest import arrow_records
    from models.inference import load_predictor, predict_joint, predict_marginal
    from planner.settings import study_settings
    from planner.support import calibrate_support_threshold
    from warehouse.connection import connect
    from warehouse.writers import write_dimension, write_shard

    db_path = Path(db_path or config.db_path)
    if data is None:
        root = av2_root or prepare_data(config)
        data = load_study_data(config, root, need_train=av2_root is None)
    runs = list(run_ids or config.run_ids)
    settings = study_settings()
    workers = max(1, config.evaluate.workers)
    shard_size = max(1, config.evaluate.shard_size)
    n_failed = 0

    def task(sid: str, role: str, joint=None, marginal=None) -> ScenarioTask:
        return ScenarioTask(data.scenarios[sid], role, data.strata[sid], data.source_paths[sid], joint, marginal)

    con = connect(db_path)
    pool = _pool(workers)
    try:
        write_dimension(con, "settings", arrow_records.setting_rows(settings))
        roles = [(sid, "support_dev") for sid in data.plan.support_dev_ids]
        roles += [(sid, "evaluation") for sid in data.plan.evaluation_ids]
        known = {r[0] for r in con.execute("select scenario_id from scenarios").fetchall()}
        todo = [(sid, role) for sid, role in roles if sid not in known]
        args = [([task(s, r) for s, r in chunk], config.planner) for _, chunk in _chunks(todo, shard_size)]
        for result in tqdm(_map(pool, scenario_dimension_shard, args), total=len(args), desc="scenarios", unit="shard"):
            for name in ("scenarios", "routes", "candidates", "recorded_outcomes", "map_geometry", "candidate_paths"):
                if name in result.tables:
                    write_dimension(con, name, result.tables[name])
            n_failed += _write_failures(con, None, result)
        usable = {r[0] for r in con.execute("select scenario_id from scenarios").fetchall()}
        dev_ids = [s for s in data.plan.support_dev_ids if s in usable]
        eval_ids = [s for s in data.plan.evaluation_ids if s in usable]

        for run in tqdm(runs, desc="evaluating runs", unit="run"):
            size, seed = parse_run_id(run)
            shards = list(_chunks(eval_ids, shard_size))
            done = {r[0] for r in con.execute("select shard_id from ingest_shards where run_id = ?", [run]).fetchall()}
            if all(f"eval-{k:05d}" in done for k, _ in shards):
                continue
            joint_path, marginal_path = config.checkpoint_path(run, "joint"), config.checkpoint_path(run, "marginal")
            _, joint_model = load_predictor(joint_path)
            _, marginal_model = load_predictor(marginal_path)
            dev = [data.scenarios[s] for s in dev_ids]
            dev_joint = predict_joint(joint_model, dev, batch_size=config.evaluate.inference_batch_size)
            stats = support_statistics([task(s, "support_dev", j) for s, j in zip(dev_ids, dev_joint, strict=True)], config.planner)
            threshold = calibrate_support_threshold(stats, coverage=config.planner.support_coverage)
            write_dimension(con, "runs", arrow_records.run_row(
                run_id=run, train_size=size, seed=seed, source="trained",
                joint_checkpoint=str(joint_path), marginal_checkpoint=str(marginal_path),
                support_threshold_m=threshold, n_params_joint=_n_params(joint_model),
                n_params_marginal=_n_params(marginal_model), config_json=_config_json(config),
            ))
            pending = [(k, ids) for k, ids in shards if f"eval-{k:05d}" not in done]
            pending_ids = [s for _, ids in pending for s in ids]
            scen = [data.scenarios[s] for s in pending_ids]
            joint = dict(zip(pending_ids, predict_joint(joint_model, scen, batch_size=config.evaluate.inference_batch_size), strict=True))
            marginal = dict(zip(pending_ids, predict_marginal(marginal_model, scen, batch_size=config.evaluate.inference_batch_size), strict=True))
            args = [
                (run, [task(s, "evaluation", joint[s], marginal[s]) for s in ids], threshold, settings, config.planner)
                for _, ids in pending
            ]
            results = _map(pool, run_fact_shard, args)
            for (k, _), result in tqdm(zip(pending, results), total=len(pending), desc=run, unit="shard", leave=False):
                write_shard(con, run, f"eval-{k:05d}", result.tables)
                n_failed += _write_failures(con, run, result)
    finally:
        if pool is not None:
            pool.shutdown()
        con.close()
    if n_failed:
        print(f"{n_failed} scenario(s) could not be processed; see the `failures` table of {db_path}")
    return n_failed


def _n_params(model) -> int:
    return int(sum(p.numel() for p in model.parameters()))


def _config_json(config: StudyConfig) -> str:
    return json.dumps(asdict(config), default=str, sort_keys=True)


# --- the whole study ------------------------------------------------------------------------------


def run_study(config: StudyConfig) -> None:
    """Data -> training -> evaluation -> tables -> figures, each step skipping what is done."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    root = prepare_data(config)
    data = load_study_data(config, root)
    train_runs(config, data)
    evaluate_runs(config, data=data)
    from analysis.tables import build_all_tables
    from figures import build_all_figures

    tables_dir = config.work_dir / "tables"
    build_all_tables(config.db_path, tables_dir, replicates=config.analysis.replicates, seed=config.analysis.bootstrap_seed)
    figures = build_all_figures(config.db_path, config.work_dir / "figures")
    print(f"warehouse: {config.db_path}\ntables:    {tables_dir}\nfigures:   {config.work_dir / 'figures'}")
    for name, path in sorted(figures.items()):
        print(f"  {name}: {path}")
