"""Benchmark warehouses at 1x, 4x, 16x and the paper's size, built through the real evaluation path.

Every store is a study work dir under the cache (`<cache>/<name>/`) with its own config, sharing one
synthetic world (`<cache>/world`, written once with `write_synthetic_world`) and one scenario cache.
Each run's forecasts are the deterministic stand-ins of `benchmarks.scale_forecasts`, written as a
Parquet file in the external-forecast contract (docs/forecast_contract.md) and evaluated by
`benchmarks/scale_evaluate.py` (`ingest.driver.evaluate_external`) as a subprocess, timed and
measured; so the warehouse is written by the driver's own per-shard code, units and transactions.

Resumable at two levels: a store's `build.json` lists the runs that finished (they are skipped), and
a killed run is resumed by the driver itself (whole units only). A finished run's forecast file is
deleted to save disk; it is deterministic, so a rerun would write the same bytes.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from benchmarks.scale_forecasts import synthetic_forecasts
from benchmarks.scale_measure import measure, repo_env

REPO = Path(__file__).resolve().parents[1]
TRAIN_SIZES = (1000, 5000)
PAPER_SEEDS = (17, 29, 43, 47, 53, 59)
WORLD_VAL = 2400  # as configs/paper.toml: room to draw 1,700 scenarios to the paper's strata
WORLD_TRAIN = 2  # external runs need no training scenes; the AV2 layout and the config need a few
WORLD_SEED = 7


@dataclass(frozen=True)
class StoreSpec:
    """One benchmark warehouse: runs (training size x seed) and scenarios per run."""

    name: str
    seeds: tuple[int, ...]
    n_support_dev: int
    n_evaluation: int

    @property
    def runs(self) -> list[tuple[str, int, int]]:
        """(run id, training size, seed) of every run, in evaluation order."""
        from ingest.config import run_id

        return [(run_id(n, s), n, s) for n in TRAIN_SIZES for s in self.seeds]

    @property
    def scenario_runs(self) -> int:
        """Runs x (support-development + evaluation) scenarios, the growth benchmark's size axis."""
        return len(self.runs) * (self.n_support_dev + self.n_evaluation)


# 1x is the demo's size (6 runs x 190 scenarios); 4x and 16x scale it; "paper" is the paper's study.
STORES: dict[str, StoreSpec] = {
    "1x": StoreSpec("1x", PAPER_SEEDS[:3], 40, 150),
    "4x": StoreSpec("4x", PAPER_SEEDS, 80, 300),
    "16x": StoreSpec("16x", PAPER_SEEDS, 320, 1200),
    "paper": StoreSpec("paper", PAPER_SEEDS, 300, 1400),
}


def default_cache() -> Path:
    """`$PAIRING_SCALE_CACHE`, else `benchmarks/.cache/scale` (git-ignored)."""
    return Path(os.environ.get("PAIRING_SCALE_CACHE", REPO / "benchmarks" / ".cache" / "scale"))


def store_dir(cache: Path, spec: StoreSpec) -> Path:
    """The store's work dir; its warehouse is `results.duckdb` inside."""
    return Path(cache) / spec.name


def db_path(cache: Path, spec: StoreSpec) -> Path:
    """The store's warehouse."""
    return store_dir(cache, spec) / "results.duckdb"


def _config_text(spec: StoreSpec, work_dir: Path, workers: int) -> str:
    return f"""# Benchmark store {spec.name} (benchmarks/bench_scale.py): synthetic world, stand-in forecasts.
[study]
name = "scale-{spec.name}"
work_dir = "{work_dir}"

[data]
av2_root = "synthetic"
synth_train = {WORLD_TRAIN}
synth_val = {n_world_val(spec)}
synth_seed = {WORLD_SEED}
synth_coupling = 1.0

[splits]
train_sizes = [{", ".join(str(n) for n in TRAIN_SIZES)}]
n_checkpoint_val = 1
n_support_dev = {spec.n_support_dev}
n_evaluation = {spec.n_evaluation}
split_seed = 0

[runs]
seeds = [{", ".join(str(s) for s in spec.seeds)}]

[evaluate]
workers = {workers}
shard_size = 32
inference_batch_size = 64
"""


def n_world_val(spec: StoreSpec) -> int:
    """Val scenes of the store's world: the paper's 2,400 per 1,700 used, so all stores have one slack."""
    return min(WORLD_VAL, math.ceil((spec.n_support_dev + spec.n_evaluation) * WORLD_VAL / 1700))


def _link_world(cache: Path, spec: StoreSpec, data: Path) -> None:
    """`data/{train,val}/<id>` links to the first scenes of the shared world (written once).

    The synthetic world's scene i has the same id and files in a world of any size, so a store's
    world is a prefix of the shared one and `prepare_data` finds every scene already written.
    """
    from scenarios.synth.world import scenario_id_for, write_synthetic_world

    world = Path(cache) / "world"
    done = world / f".complete-{WORLD_SEED}-{WORLD_TRAIN}-{WORLD_VAL}"
    if not done.exists():  # checking a written world costs a scene composition per scene, so once
        write_synthetic_world(world, n_train=WORLD_TRAIN, n_val=WORLD_VAL, seed=WORLD_SEED, workers=2)
        done.touch()
    for partition, n in (("train", WORLD_TRAIN), ("val", n_world_val(spec))):
        (data / partition).mkdir(parents=True, exist_ok=True)
        for i in range(n):
            sid = scenario_id_for(WORLD_SEED, partition, i)
            link = data / partition / sid
            if not link.is_symlink():
                link.symlink_to(world / partition / sid, target_is_directory=True)


def _link(path: Path, target: Path) -> None:
    target.mkdir(parents=True, exist_ok=True)
    if path.is_symlink() or path.exists():
        if path.resolve() != target.resolve():
            raise FileExistsError(
                f"{path} exists and is not a link to {target}; remove it or use another --out"
            )
        return
    path.symlink_to(os.path.relpath(target, path.parent))


def prepare_store(cache: Path, spec: StoreSpec, workers: int = 2) -> Path:
    """The store's folder with its config, its slice of the shared world and the shared scenario cache.

    Returns the config's path.
    """
    root = store_dir(cache, spec)
    root.mkdir(parents=True, exist_ok=True)
    _link_world(cache, spec, root / "data")
    _link(root / "cache", Path(cache) / "scenario-cache")
    config = root / "config.toml"
    text = _config_text(spec, root.resolve(), workers)
    if not config.exists() or config.read_text() != text:
        config.write_text(text)
    return config


def _read_record(path: Path) -> dict:
    return json.loads(path.read_text()) if path.exists() else {"runs": {}}


def _write_record(path: Path, record: dict) -> None:
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(record, indent=1))
    os.replace(tmp, path)


def build_record(cache: Path, spec: StoreSpec) -> dict:
    """The store's `build.json`: per finished run its measurement, and whether every run is done."""
    return _read_record(store_dir(cache, spec) / "build.json")


def is_built(cache: Path, spec: StoreSpec) -> bool:
    """Whether every run of the store finished."""
    return bool(build_record(cache, spec).get("complete"))


def _write_forecasts(data, run: str, train_size: int, out: Path) -> None:
    from ingest.forecast_export import joint_forecast_table, write_forecast_table

    ids = [*data.plan.support_dev_ids, *data.plan.evaluation_ids]
    scenarios = [data.scenarios[s] for s in ids]
    table = joint_forecast_table(scenarios, synthetic_forecasts(scenarios, run, train_size))
    tmp = out.with_suffix(".parquet.tmp")
    write_forecast_table(table, tmp)
    os.replace(tmp, out)


def build_store(cache: Path, spec: StoreSpec, workers: int = 2, timeout_s: float = 7200.0) -> dict:
    """Build (or finish) one store; returns its build record. Raises when a run's evaluation fails."""
    from ingest.config import load_config
    from ingest.study_data import load_study_data, prepare_data

    config_path = prepare_store(cache, spec, workers)
    root = store_dir(cache, spec)
    record_path = root / "build.json"
    record = _read_record(record_path)
    record["spec"] = {
        "runs": len(spec.runs),
        "n_support_dev": spec.n_support_dev,
        "n_evaluation": spec.n_evaluation,
        "scenario_runs": spec.scenario_runs,
    }
    todo = [r for r in spec.runs if r[0] not in record["runs"]]
    start = time.perf_counter()
    if todo:
        config = load_config(config_path)
        data = load_study_data(config, prepare_data(config), need_train=False)
        n_dev, n_eval = len(data.plan.support_dev_ids), len(data.plan.evaluation_ids)
        if (n_dev, n_eval) != (spec.n_support_dev, spec.n_evaluation):
            raise RuntimeError(
                f"store {spec.name}: the world gave {n_dev} + {n_eval} scenarios, not the spec's"
            )
        (root / "forecasts").mkdir(exist_ok=True)
        (root / "logs").mkdir(exist_ok=True)
        for run, size, seed in tqdm(todo, desc=f"store {spec.name}", unit="run"):
            forecasts = root / "forecasts" / f"{run}.parquet"
            if not forecasts.exists():
                _write_forecasts(data, run, size, forecasts)
            argv = [
                sys.executable, str(REPO / "benchmarks" / "scale_evaluate.py"), "--config", str(config_path),
                "--forecasts", str(forecasts), "--name", run, "--train-size", str(size), "--seed", str(seed),
            ]  # fmt: skip
            m = measure(argv, cwd=REPO, env=repo_env(REPO), timeout_s=timeout_s, mem_cap_bytes=16 * 2**30,
                        log_path=root / "logs" / f"{run}.log")  # fmt: skip
            if m.status != "ok":
                raise RuntimeError(f"store {spec.name}, run {run}: {m.status}; see {root / 'logs' / run}.log")
            record["runs"][run] = {**m.as_dict(), "scenarios": n_dev + n_eval, "first": not record["runs"]}
            forecasts.unlink()
            record["build_wall_s"] = record.get("build_wall_s", 0.0) + time.perf_counter() - start
            start = time.perf_counter()
            _write_record(record_path, record)
    db = root / "results.duckdb"
    record["complete"] = True
    record["db_bytes"] = db.stat().st_size
    record["evaluate_s"] = sum(r["wall_s"] for r in record["runs"].values())
    _write_record(record_path, record)
    return record
