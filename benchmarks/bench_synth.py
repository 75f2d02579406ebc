"""Synthetic scenarios generated per second with 1 and 2 workers (target: 1,000 in under a minute on 2 cores).

Run by hand: `.venv/bin/python benchmarks/bench_synth.py [N]`; prints one line per worker count.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from ingest.synth.world import write_synthetic_world


def main(n_scenarios: int = 200) -> None:
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as tmp:
            start = time.perf_counter()
            summary = write_synthetic_world(Path(tmp), n_scenarios, 0, seed=123, workers=workers, progress=False)
            elapsed_s = time.perf_counter() - start
        print(f"workers={workers}: {n_scenarios} scenarios in {elapsed_s:.1f} s = {n_scenarios / elapsed_s:.1f} "
              f"scenarios/s (1,000 would take {1000 * elapsed_s / n_scenarios:.0f} s); "
              f"future availability {summary.future_availability:.3f}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 200)
