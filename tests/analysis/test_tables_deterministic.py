"""`analysis.tables` writes the same bytes on every run over the same warehouse.

DuckDB's multi-threaded aggregation adds floats in a thread-dependent order. On this small
warehouse with two threads the concentration query returned a different result on each of six
runs, and of two tries of two builds one wrote a different `concentration.csv`. The analysis
connection therefore runs on one thread (`analysis.data.ANALYSIS_THREADS`). With two threads the
repeated-query test failed every time it was tried; the two-builds test is the promise itself.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from analysis.data import connect_read_only
from analysis.tables import build_all_tables
from sql import load_sql

REPEATS = 5


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_two_builds_write_byte_identical_files(tiny_warehouse: Path, tmp_path: Path) -> None:
    db = shutil.copy(tiny_warehouse, tmp_path / "results.duckdb")
    first, second = tmp_path / "first", tmp_path / "second"
    build_all_tables(db, first, replicates=200)
    build_all_tables(db, second, replicates=200)
    a, b = _files(first), _files(second)
    assert a.keys() == b.keys() and any(name.startswith("concentration.") for name in a)
    differ = sorted(name for name in a if a[name] != b[name])
    assert not differ, f"files differ between two builds: {differ}"


def test_the_aggregating_queries_repeat_exactly_on_the_analysis_connection(tiny_warehouse: Path) -> None:
    """Each float-aggregating analysis query, run repeatedly, returns the same rows bit for bit."""
    con = connect_read_only(tiny_warehouse)
    try:
        for name in ("analysis_concentration", "analysis_cells"):
            sql = load_sql(f"queries/{name}.sql")
            results = [repr(sorted(con.execute(sql).fetchall())) for _ in range(REPEATS)]  # repr: bit for bit
            assert results[0] != "[]", f"{name} returned no rows"
            assert all(r == results[0] for r in results[1:]), f"{name} changed between runs"
    finally:
        con.close()
