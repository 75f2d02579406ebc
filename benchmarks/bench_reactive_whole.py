"""Reactive outcomes' share of a whole evaluation, measured inside one `pairing evaluate --forecasts` run.

Usage: `python benchmarks/bench_reactive_whole.py [--n-evaluation 150] [--n-support 40] [--keep DIR]`.
A synthetic world of the demo's generator settings is written (its rollout states beside it, as
`pairing demo` writes them), one run of stand-in forecasts (`benchmarks.scale_forecasts`) is written
in the external-forecast contract, and `ingest.driver.evaluate_external` evaluates it into a fresh
warehouse on one worker (inline, so the timers below see every call). Everything the evaluation
does is timed as a whole: reading and validating the forecasts, support calibration, scenarios,
routes, candidates, recorded outcomes, decisions at every setting, forecast metrics, Arrow rows,
the transactional writes and the marts. Timed inside it, as the reactive part:

- the reactive rollout of every candidate (reading the world's state at t = 49 included),
- the reactive outcomes at every footprint scale, horizon and clearance reading,
- their Arrow rows and their inserts (`reactive_outcomes`, `reactive_traffic_paths`).

The issue-15 target, "reactive outcomes add at most the rest of the scenario-run (at most 2x the
whole)", reads whole / (whole - reactive) <= 2. One run is the strict case; reactive outcomes are
per scenario, so a study of R runs pays reactive / R per scenario-run (the demo: 6 runs).
"""

from __future__ import annotations

import argparse
import functools
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the repository root, for `benchmarks.*`

from benchmarks.scale_forecasts import synthetic_forecasts  # noqa: E402

DEMO_RUNS = 6  # configs/demo.toml: 2 training sizes x 3 seeds
REACTIVE_TABLES = ("reactive_outcomes", "reactive_traffic_paths")


def _config_text(work_dir: Path, n_val: int, n_support: int, n_evaluation: int) -> str:
    return f"""# bench_reactive_whole.py: one external run, a synthetic world of the demo's generator settings
[study]
name = "bench-reactive-whole"
work_dir = "{work_dir}"

[data]
av2_root = "synthetic"
synth_train = 2
synth_val = {n_val}
synth_seed = 7
synth_coupling = 1.0

[splits]
train_sizes = [1000]
n_checkpoint_val = 1
n_support_dev = {n_support}
n_evaluation = {n_evaluation}
split_seed = 0

[runs]
seeds = [17]

[evaluate]
workers = 1
shard_size = 16
inference_batch_size = 64
"""


class Timers:
    """Seconds spent inside wrapped callables, by label."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)

    def wrap(self, label: str, fn: Callable) -> Callable:
        """`fn`, timed under `label`."""

        @functools.wraps(fn)
        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.seconds[label] += time.perf_counter() - start

        return timed


def instrument(timers: Timers) -> None:
    """Time the reactive parts of the evaluation where the driver calls them (module attributes)."""
    from ingest import arrow_records, evaluate
    from warehouse import writers

    make_rollout = evaluate.reactive_rollout
    evaluate.reactive_rollout = lambda root, config: timers.wrap("rollout", make_rollout(root, config))
    evaluate.score_reactive_outcomes_by_reading = timers.wrap(
        "outcomes", evaluate.score_reactive_outcomes_by_reading
    )
    for name in ("reactive_outcome_rows", "reactive_traffic_path_rows"):
        setattr(arrow_records, name, timers.wrap("rows", getattr(arrow_records, name)))
    insert = writers._insert

    def timed_insert(con, table, data, *, only_new_keys):
        if table not in REACTIVE_TABLES:
            return insert(con, table, data, only_new_keys=only_new_keys)
        return timers.wrap("inserts", insert)(con, table, data, only_new_keys=only_new_keys)

    writers._insert = timed_insert


def main() -> None:
    """Build the world and the forecasts, evaluate once with the timers, print the shares."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--n-evaluation", type=int, default=150)
    parser.add_argument("--n-support", type=int, default=40)
    parser.add_argument("--keep", type=Path, default=None, help="work dir to keep (default: a temporary one)")
    args = parser.parse_args()
    from ingest.config import load_config
    from ingest.driver import evaluate_external
    from ingest.forecast_export import joint_forecast_table, write_forecast_table
    from ingest.study_data import load_study_data, prepare_data

    with tempfile.TemporaryDirectory() as tmp:
        work = (args.keep or Path(tmp) / "study").resolve()
        work.mkdir(parents=True, exist_ok=True)
        n_val = args.n_support + args.n_evaluation + 10
        config_path = work / "config.toml"
        config_path.write_text(_config_text(work, n_val, args.n_support, args.n_evaluation))
        config = load_config(config_path)
        data = load_study_data(config, prepare_data(config), need_train=False)
        ids = [*data.plan.support_dev_ids, *data.plan.evaluation_ids]
        scenarios = [data.scenarios[s] for s in ids]
        forecasts = work / "forecasts.parquet"
        write_forecast_table(
            joint_forecast_table(scenarios, synthetic_forecasts(scenarios, "bench", 1000)), forecasts
        )
        db = work / "results.duckdb"
        db.unlink(missing_ok=True)
        timers = Timers()
        instrument(timers)
        start = time.perf_counter()
        n_failed = evaluate_external(
            config, forecasts, "bench", fixed_mode=0, db_path=db, train_size=1000, seed=17
        )
        whole = time.perf_counter() - start
    if n_failed:
        raise SystemExit(f"{n_failed} scenario(s) failed; the timing would not be a whole evaluation")
    reactive = sum(timers.seconds.values())
    n = len(ids)
    parts = ", ".join(f"{k} {1e3 * v / n:.1f}" for k, v in sorted(timers.seconds.items()))
    print(
        f"{n} scenario-runs (support {len(data.plan.support_dev_ids)} + "
        f"evaluation {len(data.plan.evaluation_ids)})"
    )
    print(f"whole evaluation {whole:.1f} s = {1e3 * whole / n:.1f} ms per scenario-run")
    print(f"reactive {1e3 * reactive / n:.1f} ms per scenario ({parts})")
    print(f"rest {1e3 * (whole - reactive) / n:.1f} ms per scenario-run")
    print(
        f"whole / rest = {whole / (whole - reactive):.2f}x with one run; "
        f"{(whole - reactive + reactive / DEMO_RUNS) / (whole - reactive):.2f}x per scenario-run with "
        f"reactive shared by the demo's {DEMO_RUNS} runs (target <= 2)"
    )


if __name__ == "__main__":
    main()
