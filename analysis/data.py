"""Load the marts the analysis needs (`warehouse.marts`) into dense (setting, run, scenario) arrays.

SQL (`sql/queries/analysis_*.sql`) shapes the cells; this module only reshapes them. Missing
(run, scenario) cells (a failed scenario) are carried as `present == False` with zeros in the
value arrays, so every statistic is a ratio whose denominator excludes them.

Shapes: T settings (in `settings` order), R runs (by training size, then seed), J scenarios (sorted).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import duckdb
import numpy as np
import polars as pl

from records.arrays import NDArrayBool, NDArrayFloat, NDArrayInt
from sql import load_sql


def query(con: duckdb.DuckDBPyConnection, name: str, params: dict[str, object] | None = None) -> pl.DataFrame:
    """Run `sql/queries/<name>.sql` with bind parameters and return the rows as Polars."""
    frame: pl.DataFrame = con.sql(load_sql(f"queries/{name}.sql"), params=params).pl()
    return frame


def query_scenario_run(con: duckdb.DuckDBPyConnection, name: str, params: dict[str, object]) -> pl.DataFrame:
    """`query` of a query over one scenario-run (`$run_id`, `$scenario_id`), on that one's facts only.

    The candidate-grain views it reads are evaluated over those facts (`warehouse.restricted`), not
    expanded over the whole store first: the same rows, at a cost that does not grow with the store.
    """
    from warehouse.restricted import restrict_query

    frame: pl.DataFrame = con.sql(restrict_query(load_sql(f"queries/{name}.sql")), params=params).pl()
    return frame


# DuckDB adds floats in an order that depends on how its threads split the rows, so a multi-threaded
# `avg` or `sum` can change in the last digit from one run to the next (DuckDB 2.0 manual,
# "Non-Deterministic Behavior", whose first workaround is this setting); it moved concentration.csv
# between runs. With one thread every aggregate adds its rows in scan order, so the same warehouse
# file gives the same numbers and the same table bytes every time. Measured with `analysis.tables`
# on the demo warehouse (2 cores, 3 runs each): 19.0-19.7 s CPU on one thread, 20.4-23.7 s on two,
# and no longer in wall time, so the one thread costs nothing measurable there.
ANALYSIS_THREADS = 1


def connect_read_only(db_path: str | Path) -> duckdb.DuckDBPyConnection:
    """A read-only connection through the warehouse package, on `ANALYSIS_THREADS` threads."""
    from warehouse.connection import connect  # imported late: the analysis needs it only to open files

    con = connect(db_path, read_only=True)
    con.execute(f"set threads = {ANALYSIS_THREADS}")
    return con


# What identifies a setting in the tables; the flag columns of `settings` only select settings.
SETTING_PARAMETERS = ("setting_id", "tau_m", "coupling_lambda", "footprint_scale", "horizon_s", "kind")


@dataclass(frozen=True)
class Axes:
    """Index labels of the dense arrays."""

    settings: pl.DataFrame  # (T rows) SETTING_PARAMETERS and the study-design flags (is_base, reported, ...)
    run_ids: tuple[str, ...]  # (R,)
    train_size: NDArrayInt  # (R,)
    seed: NDArrayInt  # (R,)
    scenario_ids: tuple[str, ...]  # (J,)
    strata: tuple[str, ...]  # stratum names; codes index this tuple
    stratum_code: NDArrayInt  # (J,)

    @property
    def setting_parameters(self) -> pl.DataFrame:
        """(T rows) the settings' `SETTING_PARAMETERS` without the flags: what the tables show."""
        return self.settings.select(SETTING_PARAMETERS)

    @property
    def setting_ids(self) -> tuple[str, ...]:
        """(T,) setting ids in array order."""
        return tuple(self.settings["setting_id"].to_list())

    def setting_index(self, setting_id: str) -> int:
        """Position of a setting on the T axis."""
        try:
            return self.setting_ids.index(setting_id)
        except ValueError:
            raise KeyError(f"setting {setting_id!r} has no analysis cells") from None

    @property
    def train_sizes(self) -> tuple[int, ...]:
        """Distinct training sizes, ascending."""
        return tuple(int(s) for s in np.unique(self.train_size))

    def runs_of_size(self, train_size: int) -> NDArrayInt:
        """Indices on the R axis of the runs trained on `train_size` scenarios."""
        return np.flatnonzero(self.train_size == train_size)


@dataclass(frozen=True)
class StudyCells:
    """Funnel counts and scenario regrets per (setting, run, scenario); every array is (T, R, J)."""

    axes: Axes
    present: NDArrayBool
    regret_joint: NDArrayFloat
    regret_control: NDArrayFloat
    regret_diff: NDArrayFloat  # control minus joint, routes averaged within the scenario
    n_routes: NDArrayFloat
    n_cost_changed: NDArrayFloat
    n_rank_changed: NDArrayFloat
    n_preselection_changed: NDArrayFloat
    n_selection_changed: NDArrayFloat
    n_fallback_removed: NDArrayFloat
    n_fallback_routes: NDArrayFloat
    n_overlap_avoided: NDArrayFloat
    n_overlap_caused: NDArrayFloat


@dataclass(frozen=True)
class ConcentrationCells:
    """Candidate means per (setting, run, scenario) of the conditioned concentration; (T, R, J)."""

    axes: Axes
    present: NDArrayBool
    neff_joint: NDArrayFloat
    neff_control: NDArrayFloat
    kl: NDArrayFloat
    tv: NDArrayFloat


_CELL_MEASURES = (
    "regret_joint", "regret_control", "regret_diff", "n_routes", "n_cost_changed", "n_rank_changed",
    "n_preselection_changed", "n_selection_changed", "n_fallback_removed", "n_fallback_routes",
    "n_overlap_avoided", "n_overlap_caused",
)  # fmt: skip
_CONCENTRATION_MEASURES = ("neff_joint", "neff_control", "kl", "tv")


def _axes(con: duckdb.DuckDBPyConnection, cells: pl.DataFrame) -> Axes:
    if cells.height == 0:
        raise ValueError("the warehouse has no analysis cells (route_contrasts / scenario_effects are empty)")
    settings = query(con, "analysis_settings")
    settings = settings.filter(pl.col("setting_id").is_in(cells["setting_id"].unique().implode()))
    runs = query(con, "analysis_runs").filter(pl.col("run_id").is_in(cells["run_id"].unique().implode()))
    scen = cells.select("scenario_id", "stratum").unique().sort("scenario_id")
    if scen["scenario_id"].n_unique() != scen.height:
        raise ValueError("a scenario appears with more than one stratum in scenario_effects")
    strata = tuple(sorted(scen["stratum"].unique().to_list()))
    codes = np.array([strata.index(s) for s in scen["stratum"].to_list()], dtype=np.int64)
    return Axes(
        settings=settings,
        run_ids=tuple(runs["run_id"].to_list()),
        train_size=runs["train_size"].to_numpy().astype(np.int64),
        seed=runs["seed"].to_numpy().astype(np.int64),
        scenario_ids=tuple(scen["scenario_id"].to_list()),
        strata=strata,
        stratum_code=codes,
    )


def _dense(
    frame: pl.DataFrame, axes: Axes, measures: tuple[str, ...]
) -> tuple[NDArrayBool, tuple[NDArrayFloat, ...]]:
    """Scatter long rows into (T, R, J) arrays; absent cells are False / 0."""
    index = frame.join(
        pl.DataFrame({"setting_id": axes.setting_ids, "t": range(len(axes.setting_ids))}), on="setting_id"
    ).join(
        pl.DataFrame({"run_id": axes.run_ids, "r": range(len(axes.run_ids))}), on="run_id"
    ).join(
        pl.DataFrame({"scenario_id": axes.scenario_ids, "j": range(len(axes.scenario_ids))}), on="scenario_id"
    )  # fmt: skip
    shape = (len(axes.setting_ids), len(axes.run_ids), len(axes.scenario_ids))
    t, r, j = (index[c].to_numpy() for c in ("t", "r", "j"))
    present = np.zeros(shape, dtype=bool)
    present[t, r, j] = True
    if present.sum() != index.height:
        raise ValueError("duplicate (setting, run, scenario) cells in the analysis query")
    arrays = []
    for name in measures:
        values = index[name].cast(pl.Float64).to_numpy()
        if np.isnan(values).any():
            raise ValueError(f"column {name} has NULL values in present cells")
        out = np.zeros(shape)
        out[t, r, j] = values
        arrays.append(out)
    return present, tuple(arrays)


def load_study_cells(con: duckdb.DuckDBPyConnection) -> StudyCells:
    """Funnel counts and regrets of every setting, run and scenario."""
    frame = query(con, "analysis_cells")
    axes = _axes(con, frame)
    present, arrays = _dense(frame, axes, _CELL_MEASURES)
    return StudyCells(axes, present, *arrays)


def load_concentration_cells(con: duckdb.DuckDBPyConnection, axes: Axes) -> ConcentrationCells:
    """Candidate-averaged N_eff, KL and TV on the same axes as the study cells."""
    frame = query(con, "analysis_concentration")
    present, arrays = _dense(frame, axes, _CONCENTRATION_MEASURES)
    return ConcentrationCells(axes, present, *arrays)
