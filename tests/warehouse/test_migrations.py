"""Migrations run once, in order; the warehouse documents every column; read-only opening is checked."""

from __future__ import annotations

from pathlib import Path

import duckdb
import pytest

from warehouse.connection import connect
from warehouse.errors import MissingWarehouseError, WarehouseError
from warehouse.migrations import SCHEMA_VERSION, VIEW_ORDER, migrate, migration_files

CONTRACT_TABLES = (
    "schema_version",
    "runs",
    "scenarios",
    "routes",
    "candidates",
    "settings",
    "mode_probs",
    "av_mode_distances",
    "candidate_support",
    "route_support",
    "traffic_costs",
    "fallback_costs",
    "recorded_outcomes",
    "route_decisions",
    "route_comparisons",
    "forecast_metrics",
    "map_geometry",
    "candidate_paths",
    "forecast_paths",
    "failures",
    "ingest_shards",
    "intervals",
)


def test_migrations_are_recorded_once_in_order(memory_con: duckdb.DuckDBPyConnection) -> None:
    rows = memory_con.execute("select version, name from schema_version order by version").fetchall()
    assert [v for v, _ in rows] == list(range(1, SCHEMA_VERSION + 1))
    assert [n for _, n in rows] == [name for _, name, _ in migration_files()]
    assert migrate(memory_con) == SCHEMA_VERSION
    assert memory_con.execute("select count(*) from schema_version").fetchall()[0][0] == SCHEMA_VERSION


def test_every_contract_table_and_view_exists(memory_con: duckdb.DuckDBPyConnection) -> None:
    tables = {r[0] for r in memory_con.execute("select table_name from duckdb_tables()").fetchall()}
    views = {
        r[0] for r in memory_con.execute("select view_name from duckdb_views() where not internal").fetchall()
    }
    assert set(CONTRACT_TABLES) <= tables
    assert set(VIEW_ORDER) <= views


def test_every_table_and_column_has_a_comment(memory_con: duckdb.DuckDBPyConnection) -> None:
    uncommented_tables = memory_con.execute(
        "select table_name from duckdb_tables() where comment is null or comment = ''"
    ).fetchall()
    uncommented_columns = memory_con.execute(
        "select c.table_name, c.column_name from duckdb_columns() as c "
        "join duckdb_tables() as t on t.table_name = c.table_name and t.schema_name = c.schema_name "
        "where c.comment is null or c.comment = ''"
    ).fetchall()
    uncommented_views = memory_con.execute(
        "select view_name from duckdb_views() where not internal and (comment is null or comment = '')"
    ).fetchall()
    assert uncommented_tables == []
    assert uncommented_columns == []
    assert uncommented_views == []


def test_read_only_connection_to_missing_file_names_the_path(tmp_path: Path) -> None:
    missing = tmp_path / "nowhere.duckdb"
    with pytest.raises(MissingWarehouseError, match="nowhere.duckdb"):
        connect(missing, read_only=True)
    assert not missing.exists()


def test_read_only_connection_to_unmigrated_file_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "bare.duckdb"
    duckdb.connect(str(path)).close()
    with pytest.raises(WarehouseError, match="schema version 0"):
        connect(path, read_only=True)


def test_writable_reopen_keeps_data_and_version(tmp_path: Path) -> None:
    path = tmp_path / "w.duckdb"
    con = connect(path)
    con.execute("insert into failures values ('r', 's', 'read', 'x', now())")
    con.close()
    con = connect(path)
    assert con.execute("select count(*) from failures").fetchall()[0][0] == 1
    assert con.execute("select max(version) from schema_version").fetchall()[0][0] == SCHEMA_VERSION
    con.close()
    ro = connect(path, read_only=True)
    with pytest.raises(duckdb.Error):
        ro.execute("insert into failures values ('r', 't', 'read', 'x', now())")
    ro.close()
