"""The stored marts equal their views (`warehouse.marts.check_sql`, one template for every mart).

They stay equal through ingest, a replaced run and an upgrade from a schema-version-9 warehouse; a
query restricted to one scenario-run (`warehouse.restricted`) gives the views' rows.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import duckdb
import pytest

from sql import SQL_ROOT, load_sql
from tests.support.warehouse_builder import build_warehouse, settings_by_id
from warehouse.connection import connect
from warehouse.errors import WarehouseError
from warehouse.marts import MART_KEYS, MARTS, check_sql, mart_name, source_sql
from warehouse.migrations import SCHEMA_VERSION, current_version, migration_files
from warehouse.restricted import restrict_query
from warehouse.writers import delete_run

TOLERANCE = 1e-12  # relative; measured differences of the restricted fills are <= 2e-15
SETTINGS = ("tau1-lam1-fp1-h6", "tau4-lam0-fp1-h6", "tau0.25-lam1-fp1-h6")
UPGRADE_FROM = 9  # the last schema version without marts (migration 010 adds mart_definitions)


def differences(con: duckdb.DuckDBPyConnection, view: str) -> list[tuple]:
    """Rows of the view's check query (cells where mart and view differ), on one thread."""
    con.execute("set threads = 1")
    return con.execute(check_sql(view), {"tolerance": TOLERANCE}).fetchall()


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two runs of 6 scenarios through the shard writer (which fills the marts per shard)."""
    path = tmp_path_factory.mktemp("marts") / "results.duckdb"
    return build_warehouse(
        path, train_sizes=(1000,), runs_per_size=2, n_scenarios=6, settings=settings_by_id(SETTINGS), seed=5
    )


def test_every_mart_gets_a_filled_check_query_and_a_view_that_is_no_mart_gets_none() -> None:
    for view in MARTS:
        sql = check_sql(view)
        assert "{{" not in sql and f"from {mart_name(view)}\n" in sql and f"from {view}\n" in sql, view
        assert f"using ({', '.join(MART_KEYS[view])}, column_name)" in sql, view
    with pytest.raises(WarehouseError, match="candidate_weights"):
        check_sql("candidate_weights")
    assert not list((SQL_ROOT / "queries").glob("check_mart_*.sql")), "a per-mart copy of the template"


def test_each_marts_keys_are_its_views_grain(built: Path) -> None:
    """The check joins on `MART_KEYS`: they must be columns of the view that key exactly one row."""
    con = connect(built, read_only=True)
    try:
        for view, keys in MART_KEYS.items():
            columns = {r[0] for r in con.execute(f"describe {view}").fetchall()}
            assert set(keys) <= columns, view
            n, n_keys = con.execute(
                f"select count(*), count(distinct ({', '.join(keys)})) from {view}"
            ).fetchall()[0]
            assert n == n_keys > 0, view
    finally:
        con.close()


def test_marts_hold_rows_and_equal_their_views(built: Path) -> None:
    con = connect(built, read_only=True)
    try:
        for view in MARTS:
            n = con.execute(f"select count(*) from {mart_name(view)}").fetchall()[0][0]
            assert n > 0, view
            assert differences(con, view) == [], view
    finally:
        con.close()


@pytest.mark.parametrize("view", MARTS)
def test_the_check_sees_one_tampered_cell_and_one_missing_row(built: Path, tmp_path: Path, view: str) -> None:
    path = tmp_path / "tampered.duckdb"
    shutil.copy(built, path)
    con = connect(path)
    try:
        numeric = con.execute(
            "select column_name from duckdb_columns() where table_name = ? and data_type = 'DOUBLE' "
            "order by column_index limit 1",
            [mart_name(view)],
        ).fetchall()[0][0]
        con.execute(
            f"update {mart_name(view)} set {numeric} = {numeric} * (1 + 1e-9) + 1e-9 "
            f"where rowid = (select min(rowid) from {mart_name(view)})"
        )
        found = differences(con, view)
        assert len(found) == 1 and found[0][-3] == numeric
        con.execute(f"delete from {mart_name(view)} where rowid = (select max(rowid) from {mart_name(view)})")
        assert len(differences(con, view)) > 1
    finally:
        con.close()


def test_a_deleted_run_leaves_no_mart_rows_and_marts_equal_views(built: Path, tmp_path: Path) -> None:
    path = tmp_path / "deleted.duckdb"
    shutil.copy(built, path)
    con = connect(path)
    try:
        deleted = delete_run(con, "n1000-s0")
        assert deleted[mart_name("route_contrasts")] > 0
        for view in MARTS:
            left = con.execute(f"select count(*) from {mart_name(view)} where run_id = 'n1000-s0'").fetchall()
            assert left[0][0] == 0
            assert differences(con, view) == [], view
    finally:
        con.close()


def as_schema_version(path: Path, version: int) -> None:
    """Make `path` look like a file last migrated at `version`.

    The marts and every table of a later migration are dropped, the later `schema_version` rows
    deleted and the views marked as made from older texts (so they are re-created).
    """
    con = connect(path)
    try:
        later = [
            table
            for number, _, file in migration_files()
            if number > version
            for table in re.findall(r"^create table (\w+)", file.read_text(encoding="utf-8"), re.M | re.I)
        ]
        for view in MARTS:
            con.execute(f"drop table {mart_name(view)}")
        for table in reversed(later):
            con.execute(f"drop table {table}")
        con.execute("delete from schema_version where version > ?", [version])
        con.execute("update schema_views set sql_text = 'an older text'")
    finally:
        con.close()


def test_a_version_9_warehouse_is_upgraded_to_marts_equal_to_their_views(built: Path, tmp_path: Path) -> None:
    """Schema version 9 is the last without marts: a writable open migrates it and fills the marts."""
    con = connect(built, read_only=True)
    try:
        counts = {
            view: con.execute(f"select count(*) from {mart_name(view)}").fetchall()[0][0] for view in MARTS
        }
    finally:
        con.close()
    path = tmp_path / "v9.duckdb"
    shutil.copy(built, path)
    as_schema_version(path, UPGRADE_FROM)
    old = duckdb.connect(str(path), read_only=True)
    try:
        assert current_version(old) == UPGRADE_FROM
        tables = {r[0] for r in old.execute("select table_name from duckdb_tables()").fetchall()}
        assert not {mart_name(view) for view in MARTS} & tables and "mart_definitions" not in tables
    finally:
        old.close()
    with pytest.raises(WarehouseError, match="schema version"):
        connect(path, read_only=True)
    connect(path).close()  # the upgrade
    con = connect(path, read_only=True)
    try:
        assert current_version(con) == SCHEMA_VERSION
        for view in MARTS:
            assert con.execute(f"select count(*) from {mart_name(view)}").fetchall()[0][0] == counts[view] > 0
            assert differences(con, view) == [], view
    finally:
        con.close()


def test_the_fill_reads_only_the_units_facts() -> None:
    """The restricted source names every run fact it reads as a CTE over the unit's keys."""
    sql = source_sql("route_contrasts", True, 2)
    assert "route_decisions as (select * from main.route_decisions where run_id = $run_id" in sql
    assert "scenario_id in ($s0, $s1)" in sql
    rollup = source_sql("run_effects", False, None)
    mart = (
        "scenario_effects as (select * from main.mart_scenario_effects where run_id = $run_id order by all)"
    )
    assert mart in rollup


@pytest.mark.parametrize("name", ["analysis_candidate_costs", "figure_viewer_forecast"])
def test_a_query_restricted_to_one_scenario_run_gives_the_views_rows(built: Path, name: str) -> None:
    """`restrict_query` (the candidate-grain views over one scenario-run's facts) against the views."""
    text = load_sql(f"queries/{name}.sql")
    restricted = restrict_query(text)
    assert "av_mode_distances as (select * from main.av_mode_distances where run_id = $run_id" in restricted
    con = connect(built, read_only=True)
    try:
        routes = con.execute(
            "select run_id, scenario_id, route_id, setting_id, "
            "max(selected_candidate_id) filter (where arm = 'joint'), "
            "max(selected_candidate_id) filter (where arm = 'control') "
            "from route_decisions where setting_id = ? group by all order by all",
            [SETTINGS[0]],
        ).fetchall()
        assert len({(r[0], r[1]) for r in routes}) == 12
        for run_id, scenario_id, route_id, setting_id, joint, control in routes:
            params = {
                "run_id": run_id,
                "scenario_id": scenario_id,
                "route_id": route_id,
                "setting_id": setting_id,
            }
            if name == "figure_viewer_forecast":
                params |= {"joint_candidate_id": joint, "control_candidate_id": control}
            got = con.sql(restricted, params=params).fetchall()
            assert got and got == con.sql(text, params=params).fetchall(), (run_id, scenario_id, route_id)
    finally:
        con.close()
