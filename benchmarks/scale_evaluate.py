"""One external run into a benchmark warehouse, with the run's training size and seed.

It calls `ingest.driver.evaluate_external`, the code behind `pairing evaluate --forecasts`.

    python benchmarks/scale_evaluate.py --config CFG --forecasts F.parquet --name n1000-s17 \
        --train-size 1000 --seed 17

The command line has no `--seed` (an external run records seed 0), and the analysis needs distinct
seeds per training size, so the benchmark calls the same function with the seed; everything else
(validation of the file, support calibration, the per-shard planner work, crash-safe writes) is the
command's own path. Exit codes as `pairing evaluate`: 0 done, 2 refused, 3 some scenarios failed.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path


def main() -> int:
    """Parse the arguments and evaluate the run."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--config", required=True)
    p.add_argument("--forecasts", required=True)
    p.add_argument("--name", required=True)
    p.add_argument("--train-size", type=int, required=True)
    p.add_argument("--seed", type=int, required=True)
    args = p.parse_args()
    from ingest.config import load_config
    from ingest.driver import evaluate_external

    config = load_config(args.config)
    n_failed = evaluate_external(
        config, Path(args.forecasts), args.name, fixed_mode=0, train_size=args.train_size, seed=args.seed
    )
    return 3 if n_failed else 0


if __name__ == "__main__":
    sys.exit(main())
