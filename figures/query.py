"""Run one `sql/queries/figure_*.sql` file against the warehouse and hand back a Polars frame.

Figures read the warehouse only through these files (bind parameters, no SQL pasting), so what a
chart shows is what the warehouse says, not a recomputation in Python.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import duckdb
import polars as pl

from records.choices import data_source_note
from sql import load_sql
from warehouse.connection import connect
from warehouse.errors import WarehouseError
from warehouse.restricted import restrict_query

# Which settings a figure shows comes from the warehouse's `settings` flags (is_base, reported, in_grid,
# ...), written by ingest from planner.settings; the figure queries select by them.


class MissingRelationError(WarehouseError):
    """The warehouse lacks a table or view a figure reads: the stage that writes it has not run."""


FIGURE_THREADS = 1


@contextmanager
def open_warehouse(db_path: str | Path) -> Iterator[duckdb.DuckDBPyConnection]:
    """Read-only connection to `results.duckdb`, closed on exit.

    Opened by `warehouse.connection.connect`, so a missing file raises `MissingWarehouseError`
    naming the path and a warehouse at another schema version `WarehouseError`. One DuckDB thread,
    as in `analysis`: multi-threaded float sums add in a varying order, so figure data would differ
    in the last digit between builds.
    """
    con = connect(db_path, read_only=True)
    con.execute(f"set threads = {FIGURE_THREADS}")
    try:
        yield con
    finally:
        con.close()


def has_relation(con: duckdb.DuckDBPyConnection, name: str) -> bool:
    """Whether a table or view called `name` exists (the `intervals` table may not yet)."""
    rows = con.sql(
        "select count(*) from information_schema.tables where table_name = $name", params={"name": name}
    ).fetchall()
    return bool(rows[0][0])


def run_figure_query(
    con: duckdb.DuckDBPyConnection, name: str, params: Mapping[str, Any] | None = None
) -> pl.DataFrame:
    """Rows of `sql/queries/<name>.sql` with named bind parameters (`$tau_m` ...)."""
    return _run(con, name, load_sql(f"queries/{name}.sql"), params)


def run_scenario_run_query(
    con: duckdb.DuckDBPyConnection, name: str, params: Mapping[str, Any]
) -> pl.DataFrame:
    """`run_figure_query` of a query over one scenario-run (`$run_id`, `$scenario_id`), on its facts only.

    The candidate-grain views it reads are evaluated over that scenario-run's facts
    (`warehouse.restricted`) instead of being expanded over the whole store: the same rows.
    """
    return _run(con, name, restrict_query(load_sql(f"queries/{name}.sql")), params)


def _run(
    con: duckdb.DuckDBPyConnection, name: str, sql: str, params: Mapping[str, Any] | None
) -> pl.DataFrame:
    try:
        return con.sql(sql, params=dict(params or {})).pl()
    except duckdb.CatalogException as exc:
        raise MissingRelationError(f"query {name}: the warehouse lacks a relation it reads ({exc})") from exc


def require_columns(frame: pl.DataFrame, columns: tuple[str, ...], chart: str) -> None:
    """Raise ValueError naming the chart and the columns a frame is missing."""
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        raise ValueError(f"{chart}: frame lacks columns {missing}; has {frame.columns}")


def column_range(frame: pl.DataFrame, column: str, chart: str) -> tuple[float, float]:
    """(min, max) of a numeric column as floats; a ValueError naming the chart when it has no value.

    Polars types `Series.min()` as any Python literal or None; the charts need two numbers.
    """
    values = frame[column].cast(pl.Float64)
    lo, hi = values.min(), values.max()
    if not isinstance(lo, float) or not isinstance(hi, float):
        raise ValueError(f"{chart}: column {column} has no values")
    return lo, hi


def study_data_note(con: duckdb.DuckDBPyConnection) -> str:
    """'(synthetic world)' when the warehouse's runs read anything but an AV2 root, else ''."""
    sources = run_figure_query(con, "data_sources")["data_source"].to_list()
    return data_source_note(sources)


# Estimand names in the `intervals` table written by `analysis`.
REGRET_ESTIMAND = "regret_diff"


def query_intervals(
    con: duckdb.DuckDBPyConnection, name: str, params: Mapping[str, Any] | None = None
) -> pl.DataFrame | None:
    """Rows of an interval query, or None when the warehouse has no `intervals` table yet."""
    if not has_relation(con, "intervals"):
        return None
    return run_figure_query(con, name, params)
