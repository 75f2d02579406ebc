"""Build the calibration pool (issue 13) and calibrate the intervals on it; resumable, with progress.

Writes a known_truth-profile synthetic world at coupling 1 (`--scenarios` evaluation scenes plus the
support-development scenes, no training partition: the oracle is not trained), evaluates the oracle
run (`ingest.oracle_forecasts.OracleSource`, `--draws` continuations per scene) on every evaluation
scene through the evaluation driver into `<out>/results.duckdb`, then runs `python -m
analysis.calibration` on that warehouse. Every step skips what is done (the world writer and the
driver are resumable), so a killed run continues where it stopped. Prints each phase's wall time
and the oracle's rate (scenes per minute).

Target (issue 13): 5,000 scenes in at most 30 minutes on 2 cores. Run by hand:
`nice -n 10 .venv/bin/python benchmarks/build_calibration_pool.py --out /tmp/pool --scenarios 5000`.
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

from ingest.config import SYNTHETIC_ROOT, load_config, packaged_config  # noqa: E402
from ingest.driver import evaluate_sources  # noqa: E402
from ingest.oracle_forecasts import DEFAULT_DRAWS, ORACLE_RUN_ID, OracleSource  # noqa: E402
from ingest.study_data import load_study_data  # noqa: E402
from scenarios.synth.world import write_synthetic_world  # noqa: E402

PROFILE = "known_truth"
COUPLING = 1.0


def _phase(name: str, start: float) -> float:
    now = time.perf_counter()
    print(f"[pool] {name}: {now - start:.1f} s", flush=True)
    return now


def build_pool(
    out: Path, n_scenarios: int, n_support_dev: int, n_draws: int, workers: int, seed: int
) -> Path:
    """The world and the oracle's evaluation of it; returns the warehouse path."""
    base = load_config(packaged_config("known_truth"), work_dir=out)
    data = replace(
        base.data, av2_root=SYNTHETIC_ROOT, synth_train=0, synth_val=n_scenarios + n_support_dev,
        synth_seed=seed, synth_coupling=COUPLING,
    )  # fmt: skip
    splits = replace(base.splits, n_evaluation=n_scenarios, n_support_dev=n_support_dev, n_checkpoint_val=0)
    config = replace(base, data=data, splits=splits, evaluate=replace(base.evaluate, workers=workers))
    root = config.data_root
    start = time.perf_counter()
    write_synthetic_world(
        root, n_train=0, n_val=data.synth_val, seed=seed, coupling=COUPLING, workers=workers, profile=PROFILE
    )
    start = _phase(f"world ({data.synth_val} val scenes, profile {PROFILE}, coupling {COUPLING:g})", start)
    study = load_study_data(config, root, need_train=False, plan_path=out / "pool.splits.json")
    start = _phase(f"loaded {len(study.plan.evaluation_ids)} evaluation scenes", start)
    t0 = start
    source = OracleSource(root, ORACLE_RUN_ID, n_draws, seed=0, workers=workers)
    n_failed = evaluate_sources(config, [source], study, config.db_path)
    _phase(f"oracle evaluation ({n_failed} failed)", start)
    elapsed = time.perf_counter() - t0
    n = len(study.plan.evaluation_ids) + len(study.plan.support_dev_ids)
    print(f"[pool] oracle rate: {n / max(elapsed, 1e-9) * 60:.0f} scenes/min over {n} scenes "
          f"(whatever of them was already done counts as free)", flush=True)  # fmt: skip
    return config.db_path


def main(argv: list[str] | None = None) -> None:
    """CLI: build the pool, then calibrate."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, required=True, help="work folder (world, warehouse, split plan)")
    p.add_argument("--scenarios", type=int, default=5_000, help="evaluation scenes of the pool")
    p.add_argument("--support-dev", type=int, default=40, help="support-development scenes")
    p.add_argument("--draws", type=int, default=DEFAULT_DRAWS, help="oracle continuations per scene")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--seed", type=int, default=13, help="world seed (configs/known_truth.toml's synth_seed)")
    p.add_argument("--studies", type=int, default=200)
    p.add_argument("--sizes", default="150,1400,5000")
    p.add_argument("--replicates", type=int, default=2_000, help="bootstrap replicates per study")
    p.add_argument("--skip-calibration", action="store_true")
    args = p.parse_args(argv)
    start = time.perf_counter()
    db = build_pool(args.out, args.scenarios, args.support_dev, args.draws, args.workers, args.seed)
    if args.skip_calibration:
        return
    from analysis.calibration import main as calibration_main

    t0 = time.perf_counter()
    calibration_main(["--db", str(db), "--studies", str(args.studies), "--sizes", args.sizes,
                      "--replicates", str(args.replicates)])  # fmt: skip
    _phase("calibration", t0)
    _phase("total", start)


if __name__ == "__main__":
    main()
