"""Time the analysis arithmetic at the paper's size on synthetic arrays (run by hand, prints numbers).

Paper size: 12 runs (2 sizes x 6 seeds) x 1,400 scenarios in the six fixed strata, every study
setting (55), 10,000 replicates. Measures (1) every estimand and interval of every table, vectorized
(draws + fixed-run + crossed + stratified + seed-t for regret and selection change, concentration,
matching path, funnel and sweep tables); (2) one setting, vectorized; (3) one setting with a plain
loop over replicates (timed on a subset of replicates and scaled linearly to 10,000).
Arrays stand in for the warehouse because building a 1,400-scenario synthetic warehouse takes
minutes; loading time from DuckDB is not included.

    .venv/bin/python benchmarks/bench_bootstrap.py [--replicates 10000] [--loop-replicates 500]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import polars as pl

from analysis.concentration import concentration_rows, concentration_table
from analysis.data import Axes, ConcentrationCells, StudyCells
from analysis.effects import effect_rows
from analysis.estimands import draw_resamples, ratio_intervals
from analysis.funnel import funnel_table
from analysis.intervals import percentile_bounds, seed_t_bounds
from analysis.matching import matching_rows, select_matching_taus
from analysis.sweeps import sweep_table
from planner.settings import study_settings  # benchmark only: the analysis reads settings from SQL

STRATUM_SIZES = (672, 28, 56, 462, 14, 168)


def synthetic_inputs(rng: np.random.Generator) -> tuple[StudyCells, ConcentrationCells]:
    """Cells shaped like the paper's study (values random, structure realistic)."""
    grid = study_settings()
    settings = pl.DataFrame(
        {
            "setting_id": [s.setting_id for s in grid],
            "tau_m": [s.tau_m for s in grid],
            "coupling_lambda": [s.coupling_lambda for s in grid],
            "footprint_scale": [s.footprint_scale for s in grid],
            "horizon_s": [s.horizon_s for s in grid],
            "kind": [s.kind.value for s in grid],
        }
    ).sort("setting_id")
    sizes = np.repeat([1000, 5000], 6).astype(np.int64)
    n_scen = sum(STRATUM_SIZES)
    axes = Axes(
        settings=settings,
        run_ids=tuple(f"n{s}-s{k}" for s, k in zip(sizes, list(range(6)) * 2, strict=True)),
        train_size=sizes,
        seed=np.tile(np.arange(6), 2).astype(np.int64),
        scenario_ids=tuple(f"s{j:04d}" for j in range(n_scen)),
        strata=tuple(f"h{h}" for h in range(6)),
        stratum_code=np.repeat(np.arange(6), STRATUM_SIZES).astype(np.int64),
    )
    shape = (settings.height, 12, n_scen)
    present = np.ones(shape, dtype=bool)
    routes = np.broadcast_to(rng.integers(1, 5, size=n_scen).astype(float), shape).copy()
    changed = np.minimum(routes, rng.binomial(1, 0.08, size=shape))
    sparse = rng.binomial(1, 0.12, size=shape)
    regret_joint = sparse * rng.exponential(3.0, size=shape)
    regret_control = sparse * rng.exponential(2.8, size=shape)
    zeros = np.zeros(shape)
    cells = StudyCells(
        axes, present, regret_joint, regret_control, regret_control - regret_joint, routes, routes * 0.88,
        routes * 0.26, changed, changed, zeros, zeros, zeros, zeros,
    )  # fmt: skip
    taus = settings["tau_m"].to_numpy()[:, None, None]
    neff_joint = 1.0 + 4.0 * (1 - np.exp(-taus / 3.0)) + 0.1 * rng.random(shape)
    conc = ConcentrationCells(
        axes, present, neff_joint, neff_joint + 2.0, rng.random(shape), rng.random(shape)
    )
    return cells, conc


def all_tables(cells: StudyCells, conc: ConcentrationCells, replicates: int) -> int:
    """Every estimand and interval of every table; returns the number of interval rows."""
    res = draw_resamples(cells.axes, replicates)
    effects = effect_rows(cells, res)
    conc_rows = concentration_rows(conc, res)
    concentration_table(conc, conc_rows)
    match = matching_rows(cells, select_matching_taus(conc), res)
    funnel_table(cells, effects)
    for sweep in ("lambda_tau", "footprint", "horizon", "tau"):
        sweep_table(cells.axes.settings, effects, sweep)
    return effects.height + conc_rows.height + match.height


def one_setting_vectorized(cells: StudyCells, replicates: int, t: int) -> None:
    """Fixed-run + crossed + stratified + seed-t of the regret contrast at one setting."""
    res = draw_resamples(cells.axes, replicates)
    ratio_intervals("regret_diff", cells.regret_diff[t : t + 1], cells.present[t : t + 1],
                    cells.axes.setting_ids[t : t + 1], cells.axes, res)  # fmt: skip


def one_setting_loop(cells: StudyCells, replicates: int, t: int) -> None:
    """The same four interval kinds with a Python loop over replicates (index resampling)."""
    rng = np.random.default_rng(20290728)
    x = cells.regret_diff[t]  # (R, J)
    axes = cells.axes
    n_scen = x.shape[1]
    for r in range(x.shape[0]):  # fixed-run, per run
        reps = [x[r, rng.integers(0, n_scen, n_scen)].mean() for _ in range(replicates)]
        percentile_bounds(np.array([x[r].mean()]), np.array(reps)[None])
    for stratified in (False, True):
        for size in axes.train_sizes:
            runs = axes.runs_of_size(size)
            reps = []
            for _ in range(replicates):
                seeds = runs[rng.integers(0, runs.size, runs.size)]
                if stratified:
                    scen = np.concatenate([
                        np.flatnonzero(axes.stratum_code == h)[rng.integers(0, n, n)]
                        for h, n in enumerate(STRATUM_SIZES)
                    ])  # fmt: skip
                else:
                    scen = rng.integers(0, n_scen, n_scen)
                reps.append(x[np.ix_(seeds, scen)].mean())
            percentile_bounds(np.array([0.0]), np.array(reps)[None])
    for size in axes.train_sizes:
        seed_t_bounds(x[axes.runs_of_size(size)].mean(axis=1))


def main() -> None:
    """Print the timings."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--replicates", type=int, default=10_000)
    p.add_argument("--loop-replicates", type=int, default=500)
    args = p.parse_args()
    cells, conc = synthetic_inputs(np.random.default_rng(0))
    t = cells.axes.setting_index("tau1-lam1-fp1-h6")
    print(f"cells: {cells.regret_diff.shape} (settings, runs, scenarios), B = {args.replicates}")

    start = time.perf_counter()
    n_rows = all_tables(cells, conc, args.replicates)
    all_time = time.perf_counter() - start
    print(f"every table, all settings, vectorized: {all_time:.2f} s ({n_rows} interval rows)")

    start = time.perf_counter()
    one_setting_vectorized(cells, args.replicates, t)
    vec = time.perf_counter() - start
    print(f"one setting (fixed-run + crossed + stratified + seed-t), vectorized: {vec:.3f} s")

    start = time.perf_counter()
    one_setting_loop(cells, args.loop_replicates, t)
    loop = (time.perf_counter() - start) * args.replicates / args.loop_replicates
    print(f"one setting, replicate loop: {loop:.2f} s (timed at B = {args.loop_replicates}, scaled)")
    print(f"speed-up, one setting: {loop / vec:.0f}x")
    # The all-table work in one-setting units: regret and selection change with all four methods at
    # every setting, four concentration estimands without the stratified pass (2/3 of the work), and
    # the three matching components at one setting.
    n_settings = cells.axes.settings.height
    units = 2 * n_settings + 4 * n_settings * 2 / 3 + 3
    print(
        f"projected replicate loop, every table: {loop * units:.0f} s ({units:.0f} one-setting units);"
        f" speed-up {loop * units / all_time:.0f}x"
    )


if __name__ == "__main__":
    main()
