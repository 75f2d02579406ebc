"""The table catalogue: every schema table in exactly one role, roles by columns, a key-respecting order.

The oracles are the migrated warehouse's own metadata (`duckdb_tables`, `duckdb_columns`,
`duckdb_constraints`) and the schema files' `-- Key (...)` notes, never the catalogue's lists.
"""

from __future__ import annotations

import re

import duckdb
import pytest

from warehouse import writers
from warehouse.catalogue import (
    ANALYSIS_OUTPUTS,
    DIMENSIONS,
    OPERATIONS,
    RUN_DIMENSIONS,
    RUN_FACTS,
    RUN_SCOPED,
    SCENARIO_DIMENSIONS,
    SHARD_TABLES,
    STUDY_DIMENSIONS,
    TABLES,
    UNINDEXED_FACTS,
    Role,
    read_tables,
)
from warehouse.errors import WarehouseError
from warehouse.marts import MARTS, mart_name
from warehouse.migrations import migration_files

# Created by warehouse.migrations and warehouse.marts (mart tables take their views' columns),
# not by sql/schema.
_BOOKKEEPING = {"schema_version", "schema_views", *(mart_name(view) for view in MARTS)}


def _columns(con: duckdb.DuckDBPyConnection) -> dict[str, set[str]]:
    rows = con.execute("select table_name, column_name from duckdb_columns() where not internal").fetchall()
    out: dict[str, set[str]] = {}
    for table, column in rows:
        out.setdefault(table, set()).add(column)
    return out


def test_every_table_of_a_migrated_warehouse_has_exactly_one_role(memory_con) -> None:
    tables = {r[0] for r in memory_con.execute("select table_name from duckdb_tables()").fetchall()}
    assert set(TABLES) == tables - _BOOKKEEPING
    grouped = [*STUDY_DIMENSIONS, *RUN_DIMENSIONS, *SCENARIO_DIMENSIONS, *RUN_FACTS, *OPERATIONS]
    assert sorted(grouped) == sorted(tables - _BOOKKEEPING)


def test_roles_follow_the_identifying_columns(memory_con) -> None:
    columns = _columns(memory_con)
    for name in RUN_FACTS:
        assert {"run_id", "scenario_id"} <= columns[name], name
    for name in SCENARIO_DIMENSIONS:
        assert "scenario_id" in columns[name] and "run_id" not in columns[name], name
    for name in RUN_DIMENSIONS:
        assert "run_id" in columns[name] and "scenario_id" not in columns[name], name
    for name in STUDY_DIMENSIONS:
        assert not {"run_id", "scenario_id"} & columns[name], name
    # Anchors the contract names (docs and sql/README.md) to their roles.
    assert {"mode_probs", "route_decisions", "traffic_costs"} <= set(RUN_FACTS)
    assert {"scenarios", "routes", "candidates", "recorded_outcomes"} <= set(SCENARIO_DIMENSIONS)
    assert "runs" in RUN_DIMENSIONS and "settings" in STUDY_DIMENSIONS
    assert set(DIMENSIONS) == {*STUDY_DIMENSIONS, *RUN_DIMENSIONS, *SCENARIO_DIMENSIONS}


def test_shard_order_inserts_referenced_rows_first(memory_con) -> None:
    position = {name: k for k, name in enumerate(SHARD_TABLES)}
    foreign_keys = memory_con.execute(
        "select table_name, referenced_table from duckdb_constraints() where constraint_type = 'FOREIGN KEY'"
    ).fetchall()
    checked = 0
    for table, target in foreign_keys:
        if table in position:
            assert position[target] < position[table], (table, target)
            checked += 1
    for table, (_, references) in writers.UNINDEXED_FACTS.items():
        for target, _, _ in references:
            assert position[target] < position[table], (table, target)
            checked += 1
    assert checked > 10
    assert SHARD_TABLES[-1] == "failures" and not set(SHARD_TABLES) & (set(OPERATIONS) - {"failures"})


def _schema_key_notes() -> dict[str, tuple[str, ...]]:
    """`-- Key (a, b) ... enforced by warehouse.writers` notes, each for the next `comment on table`."""
    notes: dict[str, tuple[str, ...]] = {}
    for _, _, path in migration_files():
        text = path.read_text(encoding="utf-8")
        for match in re.finditer(r"-- Key \(([^)]*)\).*?comment on table (\w+)", text, re.DOTALL):
            notes[match.group(2)] = tuple(c.strip() for c in match.group(1).split(","))
    return notes


def test_index_free_facts_have_the_keys_the_schema_documents(memory_con) -> None:
    indexed = {
        r[0]
        for r in memory_con.execute(
            "select table_name from duckdb_constraints() where constraint_type = 'PRIMARY KEY'"
        ).fetchall()
    }
    assert set(UNINDEXED_FACTS) == set(RUN_FACTS) - indexed
    assert set(writers.UNINDEXED_FACTS) == set(UNINDEXED_FACTS)
    notes = _schema_key_notes()
    for name, (key, _) in writers.UNINDEXED_FACTS.items():
        assert notes[name] == key, name


def test_a_new_migration_table_gets_its_role_from_its_columns() -> None:
    texts = [path.read_text(encoding="utf-8") for _, _, path in migration_files()]
    texts.append(
        "create table scenario_notes (scenario_id varchar primary key references scenarios (scenario_id), "
        "note varchar);\n"
        "create table run_notes (run_id varchar, scenario_id varchar, note varchar);"
    )
    tables = read_tables(texts)
    assert tables["scenario_notes"].role is Role.SCENARIO_DIMENSION
    assert tables["scenario_notes"].references == ("scenarios",)
    assert tables["run_notes"].role is Role.RUN_FACT and not tables["run_notes"].indexed
    assert list(tables).index("scenarios") < list(tables).index("scenario_notes")
    assert set(tables) - set(TABLES) == {"scenario_notes", "run_notes"}


def test_a_schema_without_a_bookkeeping_table_is_refused() -> None:
    with pytest.raises(WarehouseError, match="ingest_shards"):
        read_tables(["create table runs (run_id varchar primary key)"])


def test_run_scoped_tables_are_every_table_with_a_run_and_runs_comes_last(memory_con) -> None:
    """`writers.delete_run` deletes in this order: referencing tables before the ones they reference."""
    columns = _columns(memory_con)
    tables = {r[0] for r in memory_con.execute("select table_name from duckdb_tables()").fetchall()}
    with_run = {t for t in tables if "run_id" in columns[t]} - _BOOKKEEPING
    assert set(RUN_SCOPED) == with_run - set(ANALYSIS_OUTPUTS)
    assert {"ingest_units", "failures", "ingest_shards", "run_controls"} <= set(RUN_SCOPED)
    position = {name: k for k, name in enumerate(RUN_SCOPED)}
    foreign_keys = memory_con.execute(
        "select table_name, referenced_table from duckdb_constraints() where constraint_type = 'FOREIGN KEY'"
    ).fetchall()
    for table, target in foreign_keys:
        if table in position and target in position:
            assert position[table] < position[target], (table, target)
    assert RUN_SCOPED[-1] == "runs"
    assert {"ingest_units", "input_digests"} <= set(OPERATIONS)  # bookkeeping, not facts or dimensions
    assert TABLES["ingest_units"].role is Role.OPERATION and TABLES["input_digests"].role is Role.OPERATION
