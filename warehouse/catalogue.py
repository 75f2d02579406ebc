"""The warehouse's tables by role, read from the schema migrations themselves.

Writers, the evaluation driver and tests ask this module which tables hold what instead of keeping
lists of their own, so a table added by a migration in `sql/schema/` is classified here by its columns:
a new scenario-level table is written by the driver and accepted by the shard writer without another
edit, and a new per-run fact is checked and counted by the same code as the old ones.

A table's role follows from its identifying columns:

- study dimension: neither `run_id` nor `scenario_id` (settings, planner_config): the study's design;
- run dimension: `run_id` without `scenario_id` (runs, run_controls): one row per run;
- scenario dimension: `scenario_id` without `run_id` (scenarios, routes, candidates, ...): shared by
  every run;
- run fact: `run_id` and `scenario_id`: one run's records of one scenario, written only in shards;
- operation: the bookkeeping tables named in `OPERATIONS` (shard log, failures, intervals, units of
  work, input digests), each written by a function of its own.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from enum import StrEnum

import duckdb

from warehouse.errors import WarehouseError
from warehouse.migrations import migration_files


class Role(StrEnum):
    """What a table holds, which decides who writes it and how."""

    STUDY_DIMENSION = "study_dimension"
    RUN_DIMENSION = "run_dimension"
    SCENARIO_DIMENSION = "scenario_dimension"
    RUN_FACT = "run_fact"
    OPERATION = "operation"


# Bookkeeping: the shard commit log (`writers.write_shard`), failures (`writers.record_failure` and
# `writers.write_unit`), the analysis's interval estimates, the completed units of work and the input
# digests of migration 006 (`writers.write_unit`, `writers.write_input_digests`). Their columns look
# like facts or dimensions, so they are named here.
# `variance_components` (migration 007) is the analysis's, written beside `intervals` (`analysis.store`).
# `mart_definitions` (migration 010) records what each materialized mart was built from (`warehouse.marts`);
# the `mart_<view>` tables themselves are made from their views at run time, so they are not listed here.
OPERATIONS = (
    "ingest_shards",
    "failures",
    "intervals",
    "ingest_units",
    "input_digests",
    "variance_components",
    "mart_definitions",
    "interval_calibration",
)


@dataclass(frozen=True)
class Table:
    """One warehouse table as the migrated schema declares it."""

    name: str
    role: Role
    columns: tuple[str, ...]
    primary_key: tuple[str, ...]  # () for the index-free facts, whose key `warehouse.writers` enforces
    references: tuple[str, ...]  # tables named by its foreign keys

    @property
    def indexed(self) -> bool:
        """True when DuckDB enforces the key (a primary key); False leaves it to the writer."""
        return bool(self.primary_key)


def _role(name: str, columns: tuple[str, ...]) -> Role:
    if name in OPERATIONS:
        return Role.OPERATION
    has_run, has_scenario = "run_id" in columns, "scenario_id" in columns
    if has_run and has_scenario:
        return Role.RUN_FACT
    if has_run:
        return Role.RUN_DIMENSION
    if has_scenario:
        return Role.SCENARIO_DIMENSION
    return Role.STUDY_DIMENSION


def relation_columns(con: duckdb.DuckDBPyConnection, relation: str) -> tuple[str, ...]:
    """Column names of a table or view of the open warehouse, in their order."""
    rows = con.execute(
        "select column_name from duckdb_columns() where schema_name = 'main' and table_name = ? "
        "order by column_index",
        [relation],
    ).fetchall()
    return tuple(r[0] for r in rows)


def read_tables(migrations: Iterable[str]) -> dict[str, Table]:
    """Apply the migration texts, in order, to an empty in-memory database and describe its tables.

    Returns the tables in creation order, which puts referenced tables first: DuckDB refuses a foreign
    key to a table that does not exist yet and the drop of a referenced one, so a table rebuilt by a
    later migration references only older tables. Raises `WarehouseError` when a table named in
    `OPERATIONS` is missing, so a renamed bookkeeping table cannot turn into a fact unnoticed.
    """
    con = duckdb.connect(":memory:")
    try:
        for text in migrations:
            con.execute(text)
        rows = con.execute(
            "select table_name, list(column_name order by column_index) from duckdb_columns() "
            "where schema_name = 'main' and not internal group by table_name"
        ).fetchall()
        columns = {name: tuple(cols) for name, cols in rows}
        order = [
            r[0]
            for r in con.execute(
                "select table_name from duckdb_tables() where schema_name = 'main' order by table_oid"
            ).fetchall()
        ]
        constraints = con.execute(
            "select table_name, constraint_type, constraint_column_names, referenced_table "
            "from duckdb_constraints() where schema_name = 'main' "
            "and constraint_type in ('PRIMARY KEY', 'FOREIGN KEY') order by table_oid, constraint_index"
        ).fetchall()
    finally:
        con.close()
    primary: dict[str, tuple[str, ...]] = {}
    references: dict[str, list[str]] = {name: [] for name in order}
    for table, kind, cols, target in constraints:
        if kind == "PRIMARY KEY":
            primary[table] = tuple(cols)
        elif target not in references[table]:
            references[table].append(target)
    missing = sorted(set(OPERATIONS) - set(order))
    if missing:
        raise WarehouseError(
            f"the schema has no bookkeeping table(s) {missing} (warehouse.catalogue.OPERATIONS)"
        )
    return {
        name: Table(
            name=name,
            role=_role(name, columns[name]),
            columns=columns[name],
            primary_key=primary.get(name, ()),
            references=tuple(references[name]),
        )
        for name in order
    }


def _names(role: Role) -> tuple[str, ...]:
    return tuple(name for name, table in TABLES.items() if table.role is role)


# Every table of `sql/schema/`, in creation order (referenced tables first).
TABLES: dict[str, Table] = read_tables(path.read_text(encoding="utf-8") for _, _, path in migration_files())
STUDY_DIMENSIONS = _names(Role.STUDY_DIMENSION)
RUN_DIMENSIONS = _names(Role.RUN_DIMENSION)
SCENARIO_DIMENSIONS = _names(Role.SCENARIO_DIMENSION)
RUN_FACTS = _names(Role.RUN_FACT)
# Dimensions keep the first row per key (shared by runs, or the study's one design).
_DIMENSION_ROLES = (Role.STUDY_DIMENSION, Role.RUN_DIMENSION, Role.SCENARIO_DIMENSION)
DIMENSIONS = tuple(name for name, table in TABLES.items() if table.role in _DIMENSION_ROLES)
# Run facts without an index: `warehouse.writers` enforces their keys and references.
UNINDEXED_FACTS = tuple(name for name in RUN_FACTS if not TABLES[name].indexed)
# Written by the analysis from every run's facts (so stale once a run's facts are replaced).
ANALYSIS_OUTPUTS = tuple(
    name for name in ("intervals", "variance_components", "interval_calibration") if name in TABLES
)
# Every table holding rows of one run (a `run_id` column), referencing tables first: the order in
# which a run's records are deleted (`writers.delete_run`).
RUN_SCOPED = tuple(
    name for name in reversed(TABLES) if "run_id" in TABLES[name].columns and name not in ANALYSIS_OUTPUTS
)
# What one `write_shard` call may hold, in an order that inserts referenced rows first.
SHARD_TABLES = (*DIMENSIONS, *RUN_FACTS, "failures")
