"""Ratio estimands on (setting, run, scenario) cells with every interval method, as tidy rows.

Every reported quantity is a ratio of two sums over cells: a scenario mean is sum(x) / sum(present),
a route-weighted rate is sum(changed routes) / sum(routes). The methods:

- fixed_run: per run, scenarios resampled with replacement;
- crossed: per training size, seeds and (shared) scenario indices resampled (Owen 2007); pooled
  rows hold the training sizes fixed, resample within each, and recompute the pooled ratio;
- stratified: the crossed bootstrap with scenarios resampled within the fixed strata;
- seed_t: a t interval over the run-level ratios of one training size (n - 1 df), descriptive.

All draws are made once per analysis (`draw_resamples`) in a fixed order from one seeded generator
and reused by every estimand and setting (common random numbers), so a rebuild is identical.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import polars as pl

from analysis.bootstrap import (
    DEFAULT_CHUNK,
    DEFAULT_REPLICATES,
    DEFAULT_SEED,
    CrossedDraws,
    NDArrayCounts,
    crossed_ratio,
    draw_counts,
    draw_crossed,
    fixed_run_ratio,
    pooled_crossed_ratio,
)
from analysis.data import Axes
from analysis.intervals import DEFAULT_CONFIDENCE, percentile_bounds, seed_t_bounds
from ingest.typing import NDArrayFloat

METHODS = ("fixed_run", "crossed", "stratified", "seed_t")

INTERVAL_SCHEMA = {
    "estimand": pl.String,
    "setting_id": pl.String,
    "train_size": pl.Int32,
    "run_id": pl.String,
    "method": pl.String,
    "estimate": pl.Float64,
    "lo": pl.Float64,
    "hi": pl.Float64,
    "replicates": pl.Int32,
    "seed": pl.Int64,
}


@dataclass(frozen=True)
class Resamples:
    """The analysis's bootstrap draws: one fixed-run count matrix, crossed and stratified per size."""

    seed: int
    n_replicates: int
    fixed_run: NDArrayCounts  # (B, J), shared by every run (all runs see the same scenarios)
    train_sizes: tuple[int, ...]
    crossed: tuple[CrossedDraws, ...]  # one per training size, in train_sizes order
    stratified: tuple[CrossedDraws, ...]

    def crossed_for(self, train_size: int, stratified: bool = False) -> CrossedDraws:
        """The crossed (or stratum-preserving) draws of one training size."""
        draws = self.stratified if stratified else self.crossed
        return draws[self.train_sizes.index(train_size)]


def draw_resamples(axes: Axes, n_replicates: int = DEFAULT_REPLICATES, seed: int = DEFAULT_SEED) -> Resamples:
    """Every draw of the analysis, in a fixed order: fixed-run, crossed per size, stratified per size."""
    rng = np.random.default_rng(seed)
    n_scen = len(axes.scenario_ids)
    fixed = draw_counts(rng, n_scen, n_replicates)
    sizes = axes.train_sizes
    crossed = tuple(draw_crossed(rng, axes.runs_of_size(s).size, n_scen, n_replicates) for s in sizes)
    strat = tuple(
        draw_crossed(rng, axes.runs_of_size(s).size, n_scen, n_replicates, axes.stratum_code) for s in sizes
    )
    return Resamples(seed, n_replicates, fixed, sizes, crossed, strat)


def empty_rows() -> pl.DataFrame:
    """An interval frame with no rows."""
    return pl.DataFrame(schema=INTERVAL_SCHEMA)


def _rows(
    estimand: str,
    setting_ids: Iterable[str],
    method: str,
    estimate: NDArrayFloat,
    lo: NDArrayFloat,
    hi: NDArrayFloat,
    *,
    train_size: int | None = None,
    run_id: str | None = None,
    replicates: int | None = None,
    seed: int | None = None,
) -> pl.DataFrame:
    ids = list(setting_ids)
    n = len(ids)
    return pl.DataFrame(
        {
            "estimand": [estimand] * n,
            "setting_id": ids,
            "train_size": [train_size] * n,
            "run_id": [run_id] * n,
            "method": [method] * n,
            "estimate": np.asarray(estimate, dtype=np.float64).reshape(n),
            "lo": np.asarray(lo, dtype=np.float64).reshape(n),
            "hi": np.asarray(hi, dtype=np.float64).reshape(n),
            "replicates": [replicates] * n,
            "seed": [seed] * n,
        },
        schema=INTERVAL_SCHEMA,
    )


def _ratio(numer: NDArrayFloat, denom: NDArrayFloat, axis: tuple[int, ...]) -> NDArrayFloat:
    with np.errstate(invalid="ignore", divide="ignore"):
        return numer.sum(axis=axis) / denom.sum(axis=axis)


def ratio_intervals(
    estimand: str,
    numer: NDArrayFloat,
    denom: NDArrayFloat,
    setting_ids: tuple[str, ...],
    axes: Axes,
    resamples: Resamples,
    *,
    methods: tuple[str, ...] = METHODS,
    pooled: bool = False,
    confidence: float = DEFAULT_CONFIDENCE,
    chunk: int = DEFAULT_CHUNK,
) -> pl.DataFrame:
    """Point estimates and intervals of sum(numer) / sum(denom) per run, per size and pooled.

    Args:
        numer, denom: (K, R, J) cells of K settings (denom 0 excludes a cell).
        setting_ids: (K,) labels of the K rows.
        methods: subset of METHODS to compute.
        pooled: also the crossed / stratified ratio pooled over training sizes held fixed.

    Returns:
        Tidy interval rows (INTERVAL_SCHEMA).
    """
    unknown = set(methods) - set(METHODS)
    if unknown:
        raise ValueError(f"unknown interval methods {sorted(unknown)}; expected a subset of {METHODS}")
    numer = np.asarray(numer, dtype=np.float64)
    denom = np.broadcast_to(np.asarray(denom, dtype=np.float64), numer.shape)
    n_set, n_run, n_scen = numer.shape
    if len(setting_ids) != n_set or n_run != len(axes.run_ids) or n_scen != len(axes.scenario_ids):
        raise ValueError(f"cells {numer.shape} do not match {len(setting_ids)} settings and the axes")
    b, seed = resamples.n_replicates, resamples.seed
    per_run = _ratio(numer, denom, (2,))  # (K, R)
    frames = []
    if "fixed_run" in methods:
        reps = fixed_run_ratio(
            numer.reshape(n_set * n_run, n_scen), denom.reshape(n_set * n_run, n_scen), resamples.fixed_run, chunk
        ).reshape(n_set, n_run, b)
        for r, run_id in enumerate(axes.run_ids):
            bounds = percentile_bounds(per_run[:, r], reps[:, r], confidence)
            frames.append(
                _rows(estimand, setting_ids, "fixed_run", bounds.estimate, bounds.lo, bounds.hi,
                      train_size=int(axes.train_size[r]), run_id=run_id, replicates=b, seed=seed)
            )  # fmt: skip
    for stratified, method in ((False, "crossed"), (True, "stratified")):
        if method not in methods:
            continue
        parts = []
        for size in axes.train_sizes:
            idx = axes.runs_of_size(size)
            draws = resamples.crossed_for(size, stratified)
            parts.append((numer[:, idx], denom[:, idx], draws))
            reps = crossed_ratio(numer[:, idx], denom[:, idx], draws, chunk)
            bounds = percentile_bounds(_ratio(numer[:, idx], denom[:, idx], (1, 2)), reps, confidence)
            frames.append(
                _rows(estimand, setting_ids, method, bounds.estimate, bounds.lo, bounds.hi,
                      train_size=size, replicates=b, seed=seed)
            )  # fmt: skip
        if pooled:
            reps = pooled_crossed_ratio(parts, chunk)
            bounds = percentile_bounds(_ratio(numer, denom, (1, 2)), reps, confidence)
            frames.append(
                _rows(estimand, setting_ids, method, bounds.estimate, bounds.lo, bounds.hi, replicates=b, seed=seed)
            )
    if "seed_t" in methods:
        for size in axes.train_sizes:
            idx = axes.runs_of_size(size)
            if idx.size < 2:
                continue
            bounds = seed_t_bounds(per_run[:, idx], confidence)
            frames.append(
                _rows(estimand, setting_ids, "seed_t", bounds.estimate, bounds.lo, bounds.hi,
                      train_size=size, replicates=0)
            )  # fmt: skip
    return pl.concat(frames) if frames else empty_rows()
