"""Synthetic scenarios generated per second with 1 and 2 workers (target: 1,000 in under a minute on 2 cores).

Train scenes are their AV2 files; val scenes also get their rollout state (`scenarios.synth.rollout_state`).

Run by hand: `.venv/bin/python benchmarks/bench_synth.py [N]`; prints one line per worker count. Next to the
wall time it prints the CPU seconds per scenario (all processes) and the load average: on a shared machine
2 workers can only beat 1 when a second core is free, which the load average shows.
"""

from __future__ import annotations

import os
import resource
import sys
import tempfile
import time
from pathlib import Path

from scenarios.synth.world import write_synthetic_world


def _cpu_s() -> float:
    """User + system CPU seconds of this process and its finished children."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def main(n_scenarios: int = 200) -> None:
    """Train scenes (files only) and val scenes (files and their rollout state), 1 and 2 workers."""
    for partition in ("train", "val"):
        for workers in (1, 2):
            with tempfile.TemporaryDirectory() as tmp:
                load_before = os.getloadavg()[0]
                start, cpu_start = time.perf_counter(), _cpu_s()
                n_train, n_val = (n_scenarios, 0) if partition == "train" else (0, n_scenarios)
                summary = write_synthetic_world(
                    Path(tmp), n_train, n_val, seed=123, workers=workers, progress=False
                )
                elapsed_s, cpu_s = time.perf_counter() - start, _cpu_s() - cpu_start
            print(
                f"{partition}, workers={workers}: {n_scenarios} scenarios in {elapsed_s:.1f} s = "
                f"{n_scenarios / elapsed_s:.1f} scenarios/s "
                f"(1,000 would take {1000 * elapsed_s / n_scenarios:.0f} s); "
                f"{1000 * cpu_s / n_scenarios:.0f} CPU ms/scenario; load average before {load_before:.1f} "
                f"on {os.cpu_count()} cores; future availability {summary.future_availability:.3f}"
            )


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 200)
