"""Write interval rows back to the warehouse table `intervals`, so tables and figures are queries.

Rows replace earlier rows of the same key (estimand, setting_id, train_size, run_id, method), NULLs
compared as equal, in one transaction: a rebuild leaves exactly one row per key.
"""

from __future__ import annotations

from pathlib import Path

import duckdb
import polars as pl

from analysis.estimands import INTERVAL_SCHEMA

KEY = ("estimand", "setting_id", "train_size", "run_id", "method")


def check_unique_keys(rows: pl.DataFrame) -> None:
    """Raise if two rows share a key (the write would be ambiguous)."""
    duplicated = rows.select(KEY).is_duplicated()
    if duplicated.any():
        example = rows.filter(duplicated).row(0, named=True)
        raise ValueError(f"interval rows repeat a key, e.g. { ({k: example[k] for k in KEY}) }")


def replace_intervals(con: duckdb.DuckDBPyConnection, rows: pl.DataFrame) -> int:
    """Delete rows with the new rows' keys and insert the new rows, in one transaction; returns the count."""
    rows = rows.select(list(INTERVAL_SCHEMA)).cast(INTERVAL_SCHEMA)  # type: ignore[arg-type]
    check_unique_keys(rows)
    match = " and ".join(f"i.{k} is not distinct from n.{k}" for k in KEY)
    columns = ", ".join(INTERVAL_SCHEMA)
    con.register("_new_intervals", rows.to_arrow())
    try:
        con.execute("begin transaction")
        try:
            con.execute(f"delete from intervals i using _new_intervals n where {match}")
            con.execute(f"insert into intervals ({columns}) select {columns} from _new_intervals")
            con.execute("commit")
        except Exception:
            con.execute("rollback")
            raise
    finally:
        con.unregister("_new_intervals")
    return rows.height


def write_intervals(db_path: str | Path, rows: pl.DataFrame) -> int:
    """Open the warehouse writable (migrating it) and replace the rows' keys."""
    from warehouse.connection import connect

    con = connect(db_path)
    try:
        return replace_intervals(con, rows)
    finally:
        con.close()
