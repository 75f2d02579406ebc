"""Calibration of the intervals: do the study's 95% intervals cover the truth 95% of the time?

One run evaluated on a large pool of scenarios (the oracle at coupling 1, `benchmarks/
build_calibration_pool.py`) defines a population: each headline estimand's value on the whole pool
(regret_diff, control minus joint, and the offline selection-change rate, at the base setting and
every temperature-sweep setting) is its population value. Repeated studies of n scenarios are drawn
from the pool and each is analysed with the study's own machinery (`analysis.estimands.
ratio_intervals`: its fixed-run and stratum-preserving percentile bootstraps, from `draw_resamples`);
the share of studies whose interval contains the population value is the empirical coverage, the
share whose interval excludes zero the power.

Studies draw their scenarios with replacement by default: the pool is then the population and the
study's scenarios independent draws from it, which is what the bootstrap assumes. Drawn without
replacement (`--without-replacement`, only below the pool size) a study is a sizeable fraction of
a finite pool and the uncorrected bootstrap is too wide by about 1 / sqrt(1 - n / N), so coverage
would run above nominal for a reason that has nothing to do with the intervals; sizes at or above the
pool size are always drawn with replacement.

Each study's bootstrap seed is drawn from `--seed`, so a rerun gives identical rows.

Run as `python -m analysis.calibration --db results.duckdb [--run RUN_ID] [--studies 200]
[--sizes 150,1400,5000] [--replicates 2000] [--json]`.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import duckdb
import numpy as np
import polars as pl

from analysis.bootstrap import DEFAULT_SEED
from analysis.data import Axes, StudyCells
from analysis.estimands import Resamples, draw_resamples, ratio_intervals
from records.arrays import NDArrayFloat, NDArrayInt

METHODS = ("fixed_run", "stratified")
DEFAULT_STUDIES = 200
DEFAULT_SIZES = (150, 1400, 5000)
DEFAULT_CAL_REPLICATES = 2_000  # per study; the tables use 10,000 (percentile ends move by ~1% of a width)
ESTIMANDS = ("regret_diff", "selection_change_rate")

CALIBRATION_SCHEMA = {
    "run_id": pl.String,
    "estimand": pl.String,
    "setting_id": pl.String,
    "method": pl.String,
    "n_scenarios": pl.Int32,
    "sampling": pl.String,
    "pool_size": pl.Int32,
    "population_value": pl.Float64,
    "n_studies": pl.Int32,
    "n_valid": pl.Int32,
    "coverage": pl.Float64,
    "coverage_mc_se": pl.Float64,
    "power": pl.Float64,
    "mean_estimate": pl.Float64,
    "mean_half_width": pl.Float64,
    "replicates": pl.Int32,
    "seed": pl.Int64,
}
KEY = ("run_id", "estimand", "setting_id", "method", "n_scenarios", "sampling")

# An interval rule: (estimand, numer (K, 1, n), denom (K, 1, n), setting ids, axes, resamples,
# methods) -> interval rows (analysis.estimands.INTERVAL_SCHEMA). The default is the study's own.
IntervalRule = Callable[
    [str, NDArrayFloat, NDArrayFloat, tuple[str, ...], Axes, Resamples, tuple[str, ...]], pl.DataFrame
]


def study_rule(
    estimand: str,
    numer: NDArrayFloat,
    denom: NDArrayFloat,
    setting_ids: tuple[str, ...],
    axes: Axes,
    resamples: Resamples,
    methods: tuple[str, ...],
) -> pl.DataFrame:
    """The study's intervals (`ratio_intervals`), as the tables compute them."""
    return ratio_intervals(estimand, numer, denom, setting_ids, axes, resamples, methods=methods)


@dataclass(frozen=True)
class Pool:
    """One run's per-scenario numerators and denominators of each estimand; (K, N) arrays."""

    run_id: str
    setting_ids: tuple[str, ...]
    strata: NDArrayInt  # (N,) stratum code of each pool scenario
    numer: dict[str, NDArrayFloat]
    denom: dict[str, NDArrayFloat]

    @property
    def size(self) -> int:
        """N, the scenarios of the pool."""
        return int(self.strata.size)

    def population(self, estimand: str) -> NDArrayFloat:
        """(K,) the estimand on the whole pool: sum(numer) / sum(denom)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            value: NDArrayFloat = self.numer[estimand].sum(axis=1) / self.denom[estimand].sum(axis=1)
            return value


def pool_from_cells(cells: StudyCells, run_id: str, setting_ids: Sequence[str]) -> Pool:
    """The pool of one run: its present scenarios at the settings (absent everywhere: dropped)."""
    axes = cells.axes
    if run_id not in axes.run_ids:
        raise ValueError(f"run {run_id!r} has no analysis cells; runs: {', '.join(axes.run_ids)}")
    r = axes.run_ids.index(run_id)
    t = np.array([axes.setting_index(s) for s in setting_ids], dtype=np.int64)
    keep = np.flatnonzero(cells.present[t, r].any(axis=0))
    if keep.size == 0:
        raise ValueError(f"run {run_id!r} has no scenario at {list(setting_ids)}")

    def cut(a: NDArrayFloat) -> NDArrayFloat:
        out: NDArrayFloat = np.asarray(a[t, r][:, keep], dtype=np.float64)
        return out

    return Pool(
        run_id,
        tuple(setting_ids),
        axes.stratum_code[keep],
        {"regret_diff": cut(cells.regret_diff), "selection_change_rate": cut(cells.n_selection_changed)},
        {"regret_diff": cut(cells.present.astype(np.float64)), "selection_change_rate": cut(cells.n_routes)},
    )


def _study_axes(strata: NDArrayInt) -> Axes:
    """Axes of one simulated study: one run, n scenarios (labels only; the bootstrap needs the strata)."""
    codes = np.unique(strata)
    return Axes(
        settings=pl.DataFrame({"setting_id": ["-"]}),
        run_ids=("pool",),
        train_size=np.array([1], dtype=np.int64),
        seed=np.array([0], dtype=np.int64),
        scenario_ids=tuple(f"s{k}" for k in range(strata.size)),
        strata=tuple(str(c) for c in codes),
        stratum_code=np.searchsorted(codes, strata).astype(np.int64),
    )


def draw_study(rng: np.random.Generator, pool_size: int, n: int, with_replacement: bool) -> NDArrayInt:
    """Pool indices of one study: n draws with replacement, or without (only below the pool size)."""
    if with_replacement or n >= pool_size:
        return rng.integers(0, pool_size, size=n)
    return np.sort(rng.choice(pool_size, size=n, replace=False))


def simulate_studies(
    pool: Pool,
    sizes: Sequence[int] = DEFAULT_SIZES,
    n_studies: int = DEFAULT_STUDIES,
    replicates: int = DEFAULT_CAL_REPLICATES,
    seed: int = DEFAULT_SEED,
    *,
    with_replacement: bool = True,
    rule: IntervalRule = study_rule,
    methods: tuple[str, ...] = METHODS,
) -> pl.DataFrame:
    """Every study's intervals: one row per (size, study, estimand, setting, method), with the draw mode.

    Studies of each size are drawn from one generator seeded by (`seed`, size), each study's
    bootstrap seed from the same generator, so sizes are independent and reruns identical.
    """
    if n_studies < 1 or replicates < 1 or not sizes or min(sizes) < 2:
        raise ValueError(
            f"need studies >= 1, replicates >= 1 and sizes >= 2, got {n_studies}, {replicates}, {sizes}"
        )
    frames = []
    for n in sizes:
        rng = np.random.default_rng([seed, n])
        replaced = with_replacement or n >= pool.size
        for study in range(n_studies):
            idx = draw_study(rng, pool.size, n, with_replacement)
            axes = _study_axes(pool.strata[idx])
            resamples = draw_resamples(axes, replicates, int(rng.integers(0, 2**62)))
            for estimand in ESTIMANDS:
                rows = rule(
                    estimand, pool.numer[estimand][:, None, idx], pool.denom[estimand][:, None, idx],
                    pool.setting_ids, axes, resamples, methods,
                )  # fmt: skip
                frames.append(
                    rows.select("estimand", "setting_id", "method", "estimate", "lo", "hi").with_columns(
                        pl.lit(n, dtype=pl.Int32).alias("n_scenarios"),
                        pl.lit(study, dtype=pl.Int32).alias("study"),
                        pl.lit("with_replacement" if replaced else "without_replacement").alias("sampling"),
                    )
                )
    return pl.concat(frames)


def summarize(pool: Pool, studies: pl.DataFrame, n_studies: int, replicates: int, seed: int) -> pl.DataFrame:
    """Coverage, its Monte Carlo error, power to exclude zero, mean estimate and half-width per cell."""
    truth = pl.concat(
        pl.DataFrame(
            {"estimand": [e] * len(pool.setting_ids), "setting_id": list(pool.setting_ids),
             "population_value": pool.population(e)}
        )
        for e in ESTIMANDS
    )  # fmt: skip
    valid = pl.col("lo").is_finite() & pl.col("hi").is_finite()
    out = (
        studies.join(truth, on=["estimand", "setting_id"])
        .filter(valid)
        .group_by("estimand", "setting_id", "method", "n_scenarios", "sampling")
        .agg(
            pl.col("population_value").first(),
            pl.len().alias("n_valid"),
            ((pl.col("lo") <= pl.col("population_value")) & (pl.col("population_value") <= pl.col("hi")))
            .mean()
            .alias("coverage"),
            ((pl.col("lo") > 0) | (pl.col("hi") < 0)).mean().alias("power"),
            pl.col("estimate").mean().alias("mean_estimate"),
            ((pl.col("hi") - pl.col("lo")) / 2).mean().alias("mean_half_width"),
        )
        .with_columns(
            (pl.col("coverage") * (1 - pl.col("coverage")) / pl.col("n_valid"))
            .sqrt()
            .alias("coverage_mc_se"),
            pl.lit(pool.run_id).alias("run_id"),
            pl.lit(pool.size).alias("pool_size"),
            pl.lit(n_studies).alias("n_studies"),
            pl.lit(replicates).alias("replicates"),
            pl.lit(seed).alias("seed"),
        )
    )
    typed = out.select(list(CALIBRATION_SCHEMA)).cast(CALIBRATION_SCHEMA)  # type: ignore[arg-type]
    return typed.sort("estimand", "setting_id", "method", "n_scenarios")


def calibrate(
    pool: Pool,
    sizes: Sequence[int] = DEFAULT_SIZES,
    n_studies: int = DEFAULT_STUDIES,
    replicates: int = DEFAULT_CAL_REPLICATES,
    seed: int = DEFAULT_SEED,
    *,
    with_replacement: bool = True,
    rule: IntervalRule = study_rule,
) -> pl.DataFrame:
    """`simulate_studies` then `summarize`: the `interval_calibration` rows of one pool."""
    studies = simulate_studies(
        pool, sizes, n_studies, replicates, seed, with_replacement=with_replacement, rule=rule
    )
    return summarize(pool, studies, n_studies, replicates, seed)


def calibration_settings(axes: Axes) -> tuple[str, ...]:
    """The base setting and the temperature sweep's settings (`settings.in_tau_sweep`), base first."""
    flags = axes.settings.with_columns(
        pl.col("is_base").fill_null(False), pl.col("in_tau_sweep").fill_null(False)
    )
    chosen = flags.filter(pl.col("is_base") | pl.col("in_tau_sweep")).sort(
        "is_base", "tau_m", descending=[True, False]
    )
    if not chosen.height:
        raise ValueError("the warehouse has neither a base setting nor a temperature sweep to calibrate")
    return tuple(chosen["setting_id"].to_list())


def default_run(con: duckdb.DuckDBPyConnection) -> str:
    """The oracle run at coupling 1 (`run_forecasters`); an error naming the problem when not exactly one."""
    from analysis.data import query

    runs = query(con, "analysis_known_truth_runs")
    chosen = runs.filter((pl.col("forecaster_kind") == "oracle") & (pl.col("world_coupling") == 1.0))
    if chosen.height != 1:
        raise ValueError(
            f"the warehouse has {chosen.height} oracle runs at coupling 1 (run_forecasters); "
            "name one with --run"
        )
    return str(chosen["run_id"][0])


def write_calibration(db_path: str, rows: pl.DataFrame) -> int:
    """Replace the rows' keys in `interval_calibration` (one transaction); returns the count."""
    from analysis.store import _transaction, check_unique_keys

    check_unique_keys(rows, KEY, "interval_calibration")
    from warehouse.connection import connect

    con = connect(db_path)
    try:
        _transaction(con, [("interval_calibration", rows, KEY)])
    finally:
        con.close()
    return rows.height


def main(argv: list[str] | None = None) -> None:
    """CLI: calibrate the intervals on one run's pool, write `interval_calibration`, print the table."""
    from analysis.cli import emit
    from analysis.data import connect_read_only, load_study_cells

    p = argparse.ArgumentParser(description="Coverage and power of the 95% intervals over repeated studies.")
    p.add_argument("--db", required=True, help="warehouse file holding the pool run")
    p.add_argument("--run", help="run whose scenarios form the pool (default: the oracle at coupling 1)")
    p.add_argument("--studies", type=int, default=DEFAULT_STUDIES, help="studies per size")
    p.add_argument("--sizes", default=",".join(map(str, DEFAULT_SIZES)), help="study sizes, comma-separated")
    p.add_argument(
        "--replicates", type=int, default=DEFAULT_CAL_REPLICATES, help="bootstrap replicates per study"
    )
    p.add_argument("--seed", type=int, default=DEFAULT_SEED, help="seed of the study draws")
    p.add_argument(
        "--without-replacement",
        action="store_true",
        help="draw studies below the pool size without replacement",
    )
    p.add_argument("--json", action="store_true", help="print rows as JSON")
    p.add_argument("--no-store", action="store_true", help="do not write interval_calibration")
    args = p.parse_args(argv)
    try:
        sizes = tuple(int(s) for s in args.sizes.split(","))
    except ValueError:
        raise SystemExit(f"--sizes must be comma-separated integers, got {args.sizes!r}") from None
    con = connect_read_only(args.db)
    try:
        cells = load_study_cells(con)
        run_id = args.run or default_run(con)
    finally:
        con.close()
    pool = pool_from_cells(cells, run_id, calibration_settings(cells.axes))
    rows = calibrate(
        pool, sizes, args.studies, args.replicates, args.seed, with_replacement=not args.without_replacement
    )
    if not args.no_store:
        write_calibration(args.db, rows)
    emit(rows, args.json)


if __name__ == "__main__":
    main()
