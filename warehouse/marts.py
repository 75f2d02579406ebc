"""Materialized marts: the derived views every analysis reads, stored as tables `mart_<view>`.

The views of `sql/views/` stay the one definition of every equation; a mart only stores a view's
rows, so the analysis reads them instead of re-deriving `candidate_weight_pairs` (every candidate x
mode x setting) on each call. A mart is filled in the transaction of the facts it comes from
(`warehouse.writers.write_unit` / `write_shard` call `fill_marts`), incrementally: the rows of the
(run, scenarios) a unit wrote are inserted from the view's own text, evaluated with every run fact
it reads restricted to those keys (CTEs named like the fact tables shadow them), so each unit costs
what its own rows cost and ingest stays linear. A view that reads another mart's view reads that
mart instead (the dbt `ref`): the run-level rollups are re-aggregated per unit from the stored
scenario rows, which is cheap. Columns come from the view itself (`select *`), never from a list
here, so a view that gains a column gets it in its mart.

Assumption the restriction rests on (and `check_sql`, the template `sql/queries/check_mart.sql`
filled per mart, verifies): a row of a scenario-level mart (one with `run_id` and `scenario_id`)
depends only on that run-scenario's facts and on dimensions; a row of a run-level mart (`run_id`
without `scenario_id`) only on that run's.

`mart_definitions` (migration 010) records the digest of the view texts each mart was built from;
`ensure_marts` (run by every writable `connect`) rebuilds a mart whose digest differs (a changed
view file, a new column, a warehouse from before the migration) from the view, run by run.
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Iterable, Mapping, Sequence

import duckdb

from sql import load_sql
from warehouse.catalogue import TABLES, relation_columns
from warehouse.errors import WarehouseError
from warehouse.migrations import VIEW_ORDER, view_texts
from warehouse.restricted import restricted_ctes, sql_words, view_closure, view_reads

# The views stored as marts, chosen by measurement on the demo warehouse (sql/README.md "Marts"):
# what the analysis, the figures and the README's ad hoc questions read, at (setting, run, scenario)
# or coarser grain. The candidate-grain views (candidate_weight_pairs, candidate_weights,
# candidate_concentration, candidate_costs) stay views: stored, they would be 20-100 times larger
# than all the other marts together, and they are read only for one route at a time.
# Each mart's grain, the columns that key one row of its view: the check query joins mart and view on
# them (a key that repeats shows as unequal cells, so a wrong grain fails the check, not hides rows).
MART_KEYS: Mapping[str, tuple[str, ...]] = {
    "route_contrasts": ("run_id", "scenario_id", "route_id", "setting_id"),
    "scenario_effects": ("run_id", "scenario_id", "setting_id"),
    "run_effects": ("run_id", "setting_id"),
    "scenario_concentration": ("run_id", "scenario_id", "setting_id"),
    "run_concentration": ("run_id", "setting_id"),
}
MARTS = tuple(MART_KEYS)
PREFIX = "mart_"
# Fills run on one DuckDB thread: multi-threaded float sums add in a varying order, and a mart must
# be the same bytes on every rebuild of the same facts (the check query allows only ulp-level
# differences from the full view's own summation order).
FILL_THREADS = 1
# Scenario ids per fill statement when a mart is rebuilt from the facts already stored.
REBUILD_CHUNK = 64
# The check query's template (`check_sql`) and its placeholders, `{{name}}`.
CHECK_TEMPLATE = "queries/check_mart.sql"
_PLACEHOLDER = re.compile(r"\{\{(\w+)\}\}")


def mart_name(view: str) -> str:
    """The table that stores `view`."""
    return PREFIX + view


def check_sql(view: str) -> str:
    """The query of the cells where mart `view` differs from its view (bind `$tolerance`).

    One template, `sql/queries/check_mart.sql`, filled with the mart, the view and its grain
    (`MART_KEYS`), so every mart is checked by the same comparison. Zero rows when they are equal.
    """
    if view not in MART_KEYS:
        raise WarehouseError(f"{view!r} is no mart (warehouse.marts.MART_KEYS), so it has no check query")
    fill = {"mart": mart_name(view), "view": view, "keys": ", ".join(MART_KEYS[view])}
    template = load_sql(CHECK_TEMPLATE)
    unknown = sorted(set(_PLACEHOLDER.findall(template)) - set(fill))
    if unknown:
        raise WarehouseError(
            f"sql/{CHECK_TEMPLATE} has placeholders {unknown} that warehouse.marts does not fill"
        )
    return _PLACEHOLDER.sub(lambda m: fill[m.group(1)], template)


def _check_marts(texts: Mapping[str, str]) -> None:
    unknown = sorted(set(MARTS) - set(texts))
    if unknown:
        raise WarehouseError(f"marts {unknown} name no view of sql/views/ (warehouse.marts.MARTS)")
    unscoped = sorted(view for view, keys in MART_KEYS.items() if "run_id" not in keys)
    if unscoped:
        raise WarehouseError(
            f"marts {unscoped} have no run_id in their grain, so they cannot be filled per unit"
        )


def mart_order() -> tuple[str, ...]:
    """The marts in view order: a mart comes after every mart its view reads."""
    return tuple(name for name in VIEW_ORDER if name in MARTS)


def definition_digest(view: str, texts: Mapping[str, str] | None = None) -> str:
    """SHA-256 of the texts of `view` and every view it reads: what its mart was built from."""
    texts = view_texts() if texts is None else texts
    digest = hashlib.sha256()
    for name in view_closure([view], view_reads(texts)):
        digest.update(f"{name}\n{texts[name]}\n".encode())
    return digest.hexdigest()


def mart_dependencies() -> frozenset[str]:
    """The warehouse tables some mart's view reads, directly or through other views."""
    texts = view_texts()
    reads = view_reads(texts)
    words: set[str] = set()
    for view in MARTS:
        for name in view_closure([view], reads):
            words |= sql_words(texts[name])
    return frozenset(words & set(TABLES))


def _is_scenario_level(view: str) -> bool:
    """Whether a mart's rows are per scenario (its grain has scenario_id) or per run."""
    return "scenario_id" in MART_KEYS[view]


def source_sql(
    view: str, scenario_level: bool, n_scenarios: int | None, texts: Mapping[str, str] | None = None
) -> str:
    """`view`'s rows of run `$run_id` (and scenarios `$s0..`), computed from its own text.

    Every view it reads (not a mart) becomes a CTE of its own text, every mart it reads a CTE of the
    mart table and every run fact a CTE of the fact table restricted to the keys
    (`warehouse.restricted`), so DuckDB reads only the unit's rows. `n_scenarios` None restricts to
    the run alone.
    """
    texts = view_texts() if texts is None else texts
    keys = "run_id = $run_id"
    if n_scenarios is not None:
        keys += f" and scenario_id in ({', '.join(f'$s{k}' for k in range(n_scenarios))})"
    mart_keys = keys if scenario_level else "run_id = $run_id"
    # A mart is read in one row order (`order by all`), not in the order its units were written.
    marts = {
        name: f"select * from main.{mart_name(name)} where {mart_keys} order by all"
        for name in MARTS
        if name != view
    }
    ctes = restricted_ctes(texts[view], keys, texts, marts)
    head = ("with " + ",\n".join(ctes) + "\n") if ctes else ""
    return f"{head}select * from (\n{texts[view]}\n) as mart_source where {keys}"


def _params(run_id: str, scenario_ids: Sequence[str] | None) -> dict[str, object]:
    params: dict[str, object] = {"run_id": run_id}
    for k, sid in enumerate(scenario_ids or ()):
        params[f"s{k}"] = sid
    return params


class _OneThread:
    """Set DuckDB's threads to `FILL_THREADS` for a block, then back (the fill must be deterministic)."""

    def __init__(self, con: duckdb.DuckDBPyConnection) -> None:
        self.con = con
        self.before = 0

    def __enter__(self) -> None:
        self.before = int(self.con.execute("select current_setting('threads')").fetchall()[0][0])
        self.con.execute(f"set threads = {FILL_THREADS}")

    def __exit__(self, *exc: object) -> None:
        self.con.execute(f"set threads = {self.before}")


def _fill(
    con: duckdb.DuckDBPyConnection,
    run_id: str,
    scenario_ids: Sequence[str],
    views: Sequence[str] | None = None,
    texts: Mapping[str, str] | None = None,
) -> None:
    """Insert the rows of `run_id`'s `scenario_ids` into the marts of `views` (default: all).

    Scenario-level rows are only inserted: a unit is written once (its `ingest_units` or
    `ingest_shards` row), and a run's rows are deleted with its facts. Run-level rows are replaced.
    A mart must be the same bytes whatever units (shard size, resume) the facts came in, and DuckDB
    adds a group's floats in the order its rows arrive: so the views sum in a stated order
    (`sum(x order by key)`), and all of a unit's scenarios are filled in one statement.
    """
    texts = view_texts() if texts is None else texts
    ids = sorted(set(scenario_ids))
    for view in mart_order():
        if views is not None and view not in views:
            continue
        table = mart_name(view)
        if _is_scenario_level(view):
            if not ids:
                continue
            statements = [(source_sql(view, True, len(ids), texts), _params(run_id, ids))]
        else:
            params = _params(run_id, None)
            con.execute(f"delete from {table} where run_id = $run_id", params).fetchall()
            statements = [(source_sql(view, False, None, texts), params)]
        for sql, params in statements:
            try:
                con.execute(f"insert into {table} {sql}", params).fetchall()
            except duckdb.Error as error:
                raise WarehouseError(f"filling {table} for run {run_id}: {error}") from error


def fill_marts(con: duckdb.DuckDBPyConnection, run_id: str, scenario_ids: Sequence[str]) -> None:
    """Store the marts' rows of `run_id`'s new `scenario_ids` and re-roll the run's rollups.

    Runs inside the caller's transaction (the unit that wrote those facts), on one thread. The
    scenario rows are inserted, not replaced: facts changed outside `warehouse.writers` need
    `refresh_runs`.
    """
    with _OneThread(con):
        _fill(con, run_id, scenario_ids)


def delete_marts(con: duckdb.DuckDBPyConnection, run_id: str) -> dict[str, int]:
    """Delete every mart row of `run_id` (inside the caller's transaction); rows deleted per mart."""
    deleted = {}
    for view in mart_order():
        rows = con.execute(f"delete from {mart_name(view)} where run_id = ?", [run_id]).fetchall()
        deleted[mart_name(view)] = int(rows[0][0]) if rows else 0
    return deleted


def _fact_keys(con: duckdb.DuckDBPyConnection) -> dict[str, list[str]]:
    """run_id -> its scenario ids with facts (every fact scenario-run has `mode_probs` rows)."""
    rows = con.execute(
        "select run_id, list(distinct scenario_id order by scenario_id) from mode_probs group by run_id "
        "order by run_id"
    ).fetchall()
    return {run_id: list(ids) for run_id, ids in rows}


def refresh_runs(con: duckdb.DuckDBPyConnection, run_ids: Iterable[str] | None = None) -> None:
    """Recompute the marts of `run_ids` (default: every run) from the stored facts, chunk by chunk."""
    keys = _fact_keys(con)
    wanted = list(keys) if run_ids is None else [r for r in run_ids]
    with _OneThread(con):
        for run_id in wanted:
            delete_marts(con, run_id)
            ids = keys.get(run_id, [])
            for k in range(0, len(ids), REBUILD_CHUNK):
                _fill(con, run_id, ids[k : k + REBUILD_CHUNK])


def stale_marts(con: duckdb.DuckDBPyConnection) -> list[str]:
    """Marts whose table is missing or was built from other view texts than the current ones."""
    texts = view_texts()
    _check_marts(texts)
    stored = dict(con.execute("select mart_name, definition_digest from mart_definitions").fetchall())
    tables = {
        r[0]
        for r in con.execute("select table_name from duckdb_tables() where schema_name = 'main'").fetchall()
    }
    return [
        view
        for view in mart_order()
        if mart_name(view) not in tables or stored.get(mart_name(view)) != definition_digest(view, texts)
    ]


def ensure_marts(con: duckdb.DuckDBPyConnection) -> list[str]:
    """Rebuild every stale mart (and the marts that read it) from its view, in one transaction.

    Called after the views are current (`warehouse.connection.connect`); returns the marts rebuilt.
    A mart table is (re-)created from its view's columns, so new view columns need no edit here.
    """
    stale = stale_marts(con)
    if not stale:
        return []
    texts = view_texts()
    reads = view_reads(texts)
    rebuild = [v for v in mart_order() if any(s in view_closure([v], reads) for s in stale)]
    con.execute("begin transaction")
    try:
        for view in mart_order():
            table = mart_name(view)
            if view in rebuild:
                con.execute(f"drop table if exists {table}")
                con.execute(f"create table {table} as select * from {view} limit 0")
                con.execute(
                    f"comment on table {table} is $$Materialized rows of the {view} view (warehouse.marts).$$"
                )
                for column in relation_columns(con, table):
                    con.execute(
                        f"comment on column {table}.{column} is "
                        f"$$Column {column} of the {view} view (sql/views/{view}.sql), stored.$$"
                    )
        for view in rebuild:
            con.execute(
                "insert or replace into mart_definitions "
                "(mart_name, view_name, definition_digest, recorded_at) values (?, ?, ?, current_timestamp)",
                [mart_name(view), view, definition_digest(view, texts)],
            )
        keys = _fact_keys(con)
        with _OneThread(con):
            for run_id, ids in keys.items():
                for k in range(0, len(ids), REBUILD_CHUNK):
                    _fill(con, run_id, ids[k : k + REBUILD_CHUNK], rebuild, texts)
        con.execute("commit")
    except BaseException:
        con.execute("rollback")
        raise
    return rebuild
