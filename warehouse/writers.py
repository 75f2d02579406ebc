"""Writing Arrow tables into the warehouse: whole units of work in one transaction each.

A unit of work is what a rerun must never find half-written: one scenario's dimension rows, one
run's facts of one scenario, a run's `runs` row with its input digests. `write_unit` commits a batch
of units (their tables, their `failures` rows and one `ingest_units` row per unit, plus the shard's
`ingest_shards` log row for run facts) in ONE transaction, so a killed process leaves whole units or
nothing and "done" is the `ingest_units` row, never the presence of rows elsewhere. `transaction`
is the one place that begins and commits: every commit goes through `warehouse.commit_hook`, so the
fault-injection tests can kill the process at any commit, and writes made inside an open
`transaction` (e.g. `write_dimension` of the study design) join it instead of committing alone.
`write_shard` is the older shard writer (tests and benchmarks build warehouses with it);
dimensions are inserted only where their key is new.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass

import duckdb
import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from warehouse.catalogue import (
    ANALYSIS_OUTPUTS,
    DIMENSIONS,
    RUN_FACTS,
    RUN_SCOPED,
    SHARD_TABLES,
    TABLES,
    relation_columns,
)
from warehouse.catalogue import UNINDEXED_FACTS as _UNINDEXED_NAMES
from warehouse.commit_hook import after_commit, before_commit
from warehouse.errors import WarehouseError
from warehouse.marts import delete_marts, fill_marts, mart_dependencies, refresh_runs

PROBABILITY_SUM_TOLERANCE = 1e-6

_CANDIDATE = ("candidates", ("scenario_id", "candidate_id"), ("scenario_id", "candidate_id"))
_ROUTE = ("routes", ("scenario_id", "route_id"), ("scenario_id", "route_id"))
_SETTING = ("settings", ("setting_id",), ("setting_id",))
_RUN = ("runs", ("run_id",), ("run_id",))
# Large facts carry no index (it would multiply the file size); the writer enforces their key and
# references instead: table -> (key columns, ((referenced table, referenced columns, own columns), ...)).
# Which facts these are comes from the schema (`warehouse.catalogue`); a new one must be added here.
UNINDEXED_FACTS: dict[
    str, tuple[tuple[str, ...], tuple[tuple[str, tuple[str, ...], tuple[str, ...]], ...]]
] = {
    "av_mode_distances": (("run_id", "scenario_id", "candidate_id", "mode"), (_RUN, _CANDIDATE)),
    "candidate_support": (("run_id", "scenario_id", "candidate_id"), (_RUN, _CANDIDATE)),
    "traffic_costs": (
        ("run_id", "scenario_id", "candidate_id", "mode", "footprint_scale"),
        (_RUN, _CANDIDATE),
    ),
    "fallback_costs": (("run_id", "scenario_id", "candidate_id", "footprint_scale"), (_RUN, _CANDIDATE)),
    "route_decisions": (
        ("run_id", "scenario_id", "route_id", "setting_id", "arm"),
        (
            _RUN,
            _ROUTE,
            _SETTING,
            ("candidates", ("scenario_id", "candidate_id"), ("scenario_id", "preselected_candidate_id")),
            ("candidates", ("scenario_id", "candidate_id"), ("scenario_id", "selected_candidate_id")),
        ),
    ),
    "route_comparisons": (("run_id", "scenario_id", "route_id", "setting_id"), (_RUN, _ROUTE, _SETTING)),
    "forecast_paths": (
        ("run_id", "scenario_id", "forecast", "mode", "track_id"),
        (_RUN, ("scenarios", ("scenario_id",), ("scenario_id",))),
    ),
}


def _check_unindexed_catalogue() -> None:
    """Every index-free fact of the schema has a key and references here, naming existing columns."""
    if set(UNINDEXED_FACTS) != set(_UNINDEXED_NAMES):
        raise WarehouseError(
            f"index-free run facts of the schema {sorted(_UNINDEXED_NAMES)} differ from those whose key "
            f"warehouse.writers enforces {sorted(UNINDEXED_FACTS)}"
        )
    for name, (key, references) in UNINDEXED_FACTS.items():
        unknown = sorted(set(key) - set(TABLES[name].columns))
        for target, target_cols, own_cols in references:
            unknown += sorted(set(own_cols) - set(TABLES[name].columns))
            unknown += sorted(f"{target}.{c}" for c in set(target_cols) - set(TABLES[target].columns))
        if unknown:
            raise WarehouseError(f"table {name}: its key or references name unknown columns {unknown}")


_check_unindexed_catalogue()
_INPUT_VIEW = "_warehouse_input"


def _check_columns(con: duckdb.DuckDBPyConnection, table: str, data: pa.Table) -> None:
    """Reject unknown tables and extra or missing columns before any row is written."""
    expected = relation_columns(con, table)
    if not expected:
        raise WarehouseError(f"unknown warehouse table {table!r}")
    extra = sorted(set(data.column_names) - set(expected))
    missing = sorted(set(expected) - set(data.column_names) - {"recorded_at", "completed_at"})
    if extra or missing:
        raise WarehouseError(f"table {table}: extra columns {extra}, missing columns {missing}")


def check_probability_sums(mode_probs: pa.Table) -> None:
    """Raise unless p sums to 1 (within 1e-6) per (run_id, scenario_id): a CHECK cannot span rows."""
    if mode_probs.num_rows == 0:
        return
    sums = mode_probs.group_by(["run_id", "scenario_id"]).aggregate([("p", "sum")])
    error = np.abs(sums.column("p_sum").to_numpy() - 1.0)
    bad = np.flatnonzero(~(error <= PROBABILITY_SUM_TOLERANCE))
    if bad.size:
        first = int(bad[0])
        raise WarehouseError(
            f"table mode_probs: probabilities of run {sums.column('run_id')[first]} scenario "
            f"{sums.column('scenario_id')[first]} sum to {sums.column('p_sum')[first].as_py():.9f}, "
            f"not 1 (tolerance {PROBABILITY_SUM_TOLERANCE:g}); {bad.size} run/scenario groups affected"
        )


def _check_run_ids(table: str, data: pa.Table, run_id: str) -> None:
    if "run_id" in data.column_names and table in (*RUN_FACTS, "failures") and data.num_rows:
        others = pc.unique(pc.filter(data.column("run_id"), pc.not_equal(data.column("run_id"), run_id)))
        if len(others):
            raise WarehouseError(f"table {table}: shard of run {run_id} holds rows of run {others[0]}")


def _insert(con: duckdb.DuckDBPyConnection, table: str, data: pa.Table, *, only_new_keys: bool) -> None:
    """Insert by column name from a registered Arrow table (the caller owns the transaction)."""
    verb = "insert or ignore into" if only_new_keys else "insert into"
    con.register(_INPUT_VIEW, data)
    con.execute(f"{verb} {table} by name select * from {_INPUT_VIEW}").fetchall()
    con.unregister(_INPUT_VIEW)


def _rollback(con: duckdb.DuckDBPyConnection) -> None:
    """Roll back, then drop a leftover input view (unregistering inside an aborted transaction fails)."""
    try:
        con.execute("rollback")
    except duckdb.Error:
        pass  # no transaction left (e.g. the commit itself failed)
    try:
        con.unregister(_INPUT_VIEW)
    except duckdb.Error:
        pass


# Connections (by id) inside a `transaction`: writes there join it instead of committing alone.
_OPEN: set[int] = set()


def in_transaction(con: duckdb.DuckDBPyConnection) -> bool:
    """True inside `transaction(con, ...)`."""
    return id(con) in _OPEN


@contextmanager
def transaction(con: duckdb.DuckDBPyConnection, label: str) -> Iterator[None]:
    """One unit transaction: begin, the body, `commit_hook.before_commit`, commit, `after_commit`.

    Any exception in the body rolls everything back and propagates (`duckdb.Error` as
    `WarehouseError` naming `label`). Nested use joins the outer transaction: only the outermost
    commits, so a unit made of several writers' calls is still one commit.
    """
    if in_transaction(con):
        yield
        return
    con.execute("begin transaction")
    _OPEN.add(id(con))
    try:
        try:
            yield
            before_commit(label)
            con.execute("commit")
        except duckdb.Error as error:
            _rollback(con)
            raise WarehouseError(f"{label}: {error}") from error
        except BaseException:
            _rollback(con)
            raise
    finally:
        _OPEN.discard(id(con))
    after_commit(label)


def _check_unindexed_fact(con: duckdb.DuckDBPyConnection, table: str, data: pa.Table) -> None:
    """Key uniqueness and references of an index-free fact (inside the shard's transaction).

    Keys cannot collide with earlier shards: every scenario-run of such a fact must come with its
    `mode_probs` rows in the same shard (checked before), and `mode_probs` has a primary key.
    """
    key, references = UNINDEXED_FACTS[table]
    con.register(_INPUT_VIEW, data)
    cols = ", ".join(key)
    dup = con.execute(
        f"select {cols}, count(*) as n from {_INPUT_VIEW} group by {cols} having count(*) > 1 limit 1"
    ).fetchall()
    if dup:
        raise WarehouseError(f"table {table}: duplicate key ({cols}) = {dup[0][:-1]} ({dup[0][-1]} rows)")
    for target, target_cols, own_cols in references:
        on = " and ".join(f"t.{tc} = i.{oc}" for tc, oc in zip(target_cols, own_cols, strict=True))
        missing = con.execute(
            f"select {', '.join('i.' + c for c in own_cols)}, count(*) over () from {_INPUT_VIEW} as i "
            f"anti join {target} as t on {on} limit 1"
        ).fetchall()
        if missing:
            raise WarehouseError(
                f"table {table}: violates foreign key ({', '.join(own_cols)}) -> {target}: "
                f"{missing[0][-1]} rows refer to missing keys, first {missing[0][:-1]}"
            )
    con.unregister(_INPUT_VIEW)


def _check_scenario_runs_have_probs(tables: Mapping[str, pa.Table]) -> None:
    """Every scenario-run in an index-free fact must have its mode_probs in the same shard."""
    with_probs = set()
    if "mode_probs" in tables:
        probs = tables["mode_probs"]
        with_probs = set(
            zip(probs.column("run_id").to_pylist(), probs.column("scenario_id").to_pylist(), strict=True)
        )
    for name in UNINDEXED_FACTS:
        if name in tables and tables[name].num_rows:
            pairs = tables[name].group_by(["run_id", "scenario_id"]).aggregate([])
            found = set(
                zip(pairs.column("run_id").to_pylist(), pairs.column("scenario_id").to_pylist(), strict=True)
            )
            orphan = found - with_probs
            if orphan:
                raise WarehouseError(
                    f"table {name}: scenario-runs {sorted(orphan)[:3]} "
                    "have no mode_probs rows in this shard; "
                    "write a scenario-run's facts together in one shard"
                )


def _scenario_count(tables: Mapping[str, pa.Table]) -> int:
    ids: set[str] = set()
    for data in tables.values():
        if "scenario_id" in data.column_names:
            ids.update(pc.unique(data.column("scenario_id")).to_pylist())
    return len(ids)


def shard_recorded(con: duckdb.DuckDBPyConnection, run_id: str, shard_id: str) -> bool:
    """True when the shard was committed earlier (the driver skips its work)."""
    rows = con.execute(
        "select count(*) from ingest_shards where run_id = ? and shard_id = ?", [run_id, shard_id]
    ).fetchall()
    return bool(rows[0][0])


def _check_tables(
    con: duckdb.DuckDBPyConnection, run_id: str, tables: Mapping[str, pa.Table], what: str
) -> None:
    """Everything that can be checked before the transaction: tables, columns, run ids, p sums."""
    unknown = sorted(set(tables) - set(SHARD_TABLES))
    if unknown:
        raise WarehouseError(f"{what}: tables {unknown} cannot be written by a shard")
    for name, data in tables.items():
        _check_columns(con, name, data)
        _check_run_ids(name, data, run_id)
    if "mode_probs" in tables:
        check_probability_sums(tables["mode_probs"])
    _check_scenario_runs_have_probs(tables)


def _insert_tables(con: duckdb.DuckDBPyConnection, tables: Mapping[str, pa.Table]) -> None:
    """Insert every table, referenced tables first (inside the caller's transaction).

    Raises `WarehouseError` naming the table that failed.
    """
    for current in SHARD_TABLES:
        if current not in tables:
            continue
        try:
            only_new = current in DIMENSIONS or current == "failures"
            if current in UNINDEXED_FACTS:
                _check_unindexed_fact(con, current, tables[current])
            _insert(con, current, tables[current], only_new_keys=only_new)
        except duckdb.Error as error:
            raise WarehouseError(f"table {current}: {error}") from error


def _fill_unit_marts(con: duckdb.DuckDBPyConnection, run_id: str, tables: Mapping[str, pa.Table]) -> None:
    """The marts' rows of the scenario-runs whose facts these tables bring (same transaction)."""
    if run_id == SCENARIO_SCOPE:
        return
    facts = {name: data for name, data in tables.items() if name in RUN_FACTS}
    if facts:
        fill_marts(con, run_id, sorted(_table_scenarios(facts)))


def write_shard(
    con: duckdb.DuckDBPyConnection,
    run_id: str,
    shard_id: str,
    tables: Mapping[str, pa.Table],
    *,
    n_scenarios: int | None = None,
) -> bool:
    """Write every table of one shard and its `ingest_shards` row in ONE transaction.

    Returns False (writing nothing) when the shard is already recorded. On any error the whole
    transaction is rolled back and `WarehouseError` names the table and the problem. `n_scenarios`
    defaults to the distinct scenario ids in the tables. (The evaluation driver writes through
    `write_unit`, which also records each scenario's unit.)
    """
    what = f"shard {run_id}/{shard_id}"
    _check_tables(con, run_id, tables, what)
    count = _scenario_count(tables) if n_scenarios is None else n_scenarios
    try:
        with transaction(con, f"shard:{run_id}:{shard_id}"):
            if shard_recorded(con, run_id, shard_id):
                return False
            _insert_tables(con, tables)
            try:
                _insert_shard_row(con, run_id, shard_id, count)
            except duckdb.Error as error:
                raise WarehouseError(f"table ingest_shards: {error}") from error
            _fill_unit_marts(con, run_id, tables)
    except WarehouseError as error:
        raise WarehouseError(f"{what}: {error}") from error
    return True


def _insert_shard_row(con: duckdb.DuckDBPyConnection, run_id: str, shard_id: str, n_scenarios: int) -> None:
    con.execute(
        "insert into ingest_shards (run_id, shard_id, n_scenarios, completed_at) "
        "values (?, ?, ?, current_timestamp)",
        [run_id, shard_id, n_scenarios],
    ).fetchall()


@dataclass(frozen=True)
class Unit:
    """One unit of work: a scenario's dimension rows (run_id '*') or one run's facts of one scenario.

    `failures` are (stage, reason) of a scenario that failed in this unit; such a unit must bring no
    rows of its scenario (the writer checks), so a failed scenario contributes nothing.
    """

    scenario_id: str
    input_digest: str
    failures: tuple[tuple[str, str], ...] = ()

    @property
    def failed(self) -> bool:
        """True when the scenario failed in this unit."""
        return bool(self.failures)


SCENARIO_SCOPE = "*"  # run_id of a scenario's run-independent unit (and of reading failures)


def _table_scenarios(tables: Mapping[str, pa.Table]) -> set[str]:
    ids: set[str] = set()
    for data in tables.values():
        if "scenario_id" in data.column_names and data.num_rows:
            ids.update(pc.unique(data.column("scenario_id")).to_pylist())
    return ids


def _check_units(run_id: str, units: Sequence[Unit], tables: Mapping[str, pa.Table], what: str) -> None:
    """Each unit once; rows only of the batch's scenarios that did not fail."""
    ids = [u.scenario_id for u in units]
    if len(set(ids)) != len(ids):
        raise WarehouseError(f"{what}: a scenario appears in two units of one batch")
    in_tables = _table_scenarios(tables)
    failed = {u.scenario_id for u in units if u.failed}
    stray = sorted(in_tables - set(ids))
    if stray:
        raise WarehouseError(f"{what}: rows of scenarios {stray[:3]} that are no unit of this batch")
    partial = sorted(in_tables & failed)
    if partial:
        raise WarehouseError(
            f"{what}: scenario(s) {partial[:3]} failed but still bring rows; a failed scenario "
            "contributes none"
        )
    if run_id == SCENARIO_SCOPE and any(n in tables for n in RUN_FACTS):
        raise WarehouseError(f"{what}: scenario units cannot hold run facts")


def unit_digests(con: duckdb.DuckDBPyConnection, run_id: str) -> dict[str, tuple[str, bool]]:
    """scenario_id -> (input digest, failed) of the units of `run_id` ('*': scenario units) done so far."""
    rows = con.execute(
        "select scenario_id, input_digest, failed from ingest_units where run_id = ?", [run_id]
    ).fetchall()
    return {sid: (digest, bool(failed)) for sid, digest, failed in rows}


def write_unit(
    con: duckdb.DuckDBPyConnection,
    run_id: str,
    units: Sequence[Unit],
    tables: Mapping[str, pa.Table],
    *,
    label: str,
    shard_id: str | None = None,
) -> None:
    """Commit a batch of units in ONE transaction: their rows, failures and `ingest_units` rows.

    `run_id` is '*' for scenario units (dimension tables only) or the run of fact units. With
    `shard_id` (fact units only) the batch's `ingest_shards` log row is written too. Raises
    `WarehouseError` (nothing written) for a unit already done, rows of a failed scenario or of
    no unit, and every check of `write_shard`.
    """
    what = f"units {label}"
    if not units:
        raise WarehouseError(f"{what}: no unit to write")
    if shard_id is not None and run_id == SCENARIO_SCOPE:
        raise WarehouseError(f"{what}: scenario units have no ingest_shards row")
    _check_tables(con, run_id, tables, what)
    _check_units(run_id, units, tables, what)
    unit_rows = pa.table(
        {
            "run_id": pa.array([run_id] * len(units), pa.string()),
            "scenario_id": pa.array([u.scenario_id for u in units], pa.string()),
            "input_digest": pa.array([u.input_digest for u in units], pa.string()),
            "failed": pa.array([u.failed for u in units], pa.bool_()),
        }
    )
    failures = [(u.scenario_id, stage, reason) for u in units for stage, reason in u.failures]
    try:
        with transaction(con, label):
            _insert_tables(con, tables)
            for scenario_id, stage, reason in failures:
                _insert_failure(con, run_id, scenario_id, stage, reason)
            try:
                con.register(_INPUT_VIEW, unit_rows)
                con.execute(
                    f"insert into ingest_units select *, current_timestamp from {_INPUT_VIEW}"
                ).fetchall()
                con.unregister(_INPUT_VIEW)
            except duckdb.ConstraintException as error:
                raise WarehouseError(
                    f"table ingest_units: a unit of this batch is already done ({error})"
                ) from error
            if shard_id is not None:
                n_done = len(units) - sum(u.failed for u in units)
                _insert_shard_row(con, run_id, shard_id, n_done)
            _fill_unit_marts(con, run_id, tables)
    except WarehouseError as error:
        raise WarehouseError(f"{what}: {error}") from error


def write_input_digests(
    con: duckdb.DuckDBPyConnection, scope: str, inputs: Sequence[tuple[str, str, str]]
) -> None:
    """Record (input, digest, detail) rows of `scope` ('*' or a run id); an existing input is kept.

    Meant inside the transaction of the scope's first unit (`transaction`), so the digests and the
    rows they describe are committed together.
    """
    with transaction(con, f"inputs:{scope}"):
        for name, digest, detail in inputs:
            con.execute(
                "insert or ignore into input_digests (scope, input, digest, detail) values (?, ?, ?, ?)",
                [scope, name, digest, detail],
            ).fetchall()


def stored_input_digests(con: duckdb.DuckDBPyConnection, scope: str) -> dict[str, tuple[str, str]]:
    """The (digest, detail) of every input recorded for `scope`, by input name."""
    rows = con.execute("select input, digest, detail from input_digests where scope = ?", [scope]).fetchall()
    return {name: (digest, detail) for name, digest, detail in rows}


# Run-scoped tables that other tables reference (`runs`): DuckDB refuses to delete a row whose
# referencing rows were deleted in the same transaction, so `delete_run` keeps these rows and the
# run's next evaluation rewrites them (`write_run_row`).
_REFERENCED = {target for table in TABLES.values() for target in table.references}


def delete_run(con: duckdb.DuckDBPyConnection, run_id: str) -> dict[str, int]:
    """Delete the records of `run_id` in ONE transaction; returns rows deleted per table.

    Every table with a `run_id` column (`catalogue.RUN_SCOPED`: facts, failures, units, shard log,
    run dimensions) and the run's `input_digests` lose its rows, except the `runs` row itself, which
    DuckDB cannot delete in the same transaction as the rows that reference it: without input
    digests it marks a run to evaluate afresh, and the run's next evaluation overwrites it
    (`write_run_row`) with its new threshold. The scenario-level rows stay (other runs share them).
    The analysis outputs (`catalogue.ANALYSIS_OUTPUTS`) are cleared whole: they are derived from
    every run's facts and are written again by the next analysis. The run's mart rows
    (`warehouse.marts`) go with its facts.
    """
    if run_id == SCENARIO_SCOPE:
        raise WarehouseError("'*' is the scope of scenario units, not a run")
    deleted: dict[str, int] = {}
    with transaction(con, f"replace:{run_id}"):
        for table in RUN_SCOPED:
            if table in _REFERENCED:
                continue
            rows = con.execute(f"delete from {table} where run_id = ?", [run_id]).fetchall()
            deleted[table] = int(rows[0][0]) if rows else 0
        rows = con.execute("delete from input_digests where scope = ?", [run_id]).fetchall()
        deleted["input_digests"] = int(rows[0][0]) if rows else 0
        deleted.update(delete_marts(con, run_id))
        for table in ANALYSIS_OUTPUTS:
            rows = con.execute(f"delete from {table}").fetchall()
            deleted[table] = int(rows[0][0]) if rows else 0
    return deleted


def write_run_row(con: duckdb.DuckDBPyConnection, row: pa.Table) -> None:
    """Insert a run's `runs` row, or overwrite the stored one's columns (a replaced run's row).

    An update in place, not a delete and insert: other tables reference `runs`. Inside an open
    `transaction` it joins it.
    """
    _check_columns(con, "runs", row)
    if row.num_rows != 1:
        raise WarehouseError(f"table runs: write_run_row takes one row, got {row.num_rows}")
    columns = [c for c in row.column_names if c != "run_id"]
    assignments = ", ".join(f"{c} = i.{c}" for c in columns)
    with transaction(con, "dimension:runs"):
        try:
            con.register(_INPUT_VIEW, row)
            con.execute(f"update runs set {assignments} from {_INPUT_VIEW} as i where runs.run_id = i.run_id")
            con.execute(f"insert or ignore into runs by name select * from {_INPUT_VIEW}").fetchall()
            con.unregister(_INPUT_VIEW)
        except duckdb.Error as error:
            raise WarehouseError(f"table runs: {error}") from error
        _refresh_after_dimension(con, "runs", row)


def write_dimension(con: duckdb.DuckDBPyConnection, table: str, data: pa.Table) -> int:
    """Insert the rows of `data` whose key is new; identical (or any) re-insert of a key is a no-op.

    Returns the number of rows inserted. Meant for runs, settings and scenario-level rows; facts
    without an index go through `write_shard` / `write_unit`, which enforce their keys. Inside an
    open `transaction` the rows join it; otherwise they are committed on their own.
    """
    if table in UNINDEXED_FACTS:
        raise WarehouseError(f"table {table}: write run facts through write_shard, which checks their keys")
    _check_columns(con, table, data)
    if table == "mode_probs":
        check_probability_sums(data)
    before = con.execute(f"select count(*) from {table}").fetchall()[0][0]
    with transaction(con, f"dimension:{table}"):
        try:
            _insert(con, table, data, only_new_keys=True)
        except duckdb.Error as error:
            raise WarehouseError(f"table {table}: {error}") from error
        inserted = int(con.execute(f"select count(*) from {table}").fetchall()[0][0] - before)
        if inserted:
            _refresh_after_dimension(con, table, data)
    return inserted


def _refresh_after_dimension(con: duckdb.DuckDBPyConnection, table: str, data: pa.Table) -> None:
    """Recompute stored mart rows that a dimension written after its facts changes (same transaction).

    The driver writes dimensions before the facts that join them, so this finds no rows to redo;
    a run's row or control written later redoes that run's marts, a study or scenario dimension
    every run's.
    """
    if table not in mart_dependencies():
        return
    runs = None
    if "run_id" in data.column_names:
        runs = sorted(set(data.column("run_id").to_pylist()))
    stored = con.execute(
        "select count(*) from mode_probs"
        + (" where run_id in (select unnest(?::varchar[]))" if runs else ""),
        [runs] if runs else [],
    ).fetchall()[0][0]
    if stored:
        refresh_runs(con, runs)


def _insert_failure(
    con: duckdb.DuckDBPyConnection, run_id: str, scenario_id: str, stage: str, reason: str
) -> bool:
    rows = con.execute(
        "insert or ignore into failures (run_id, scenario_id, stage, reason, recorded_at) "
        "values (?, ?, ?, ?, current_timestamp)",
        [run_id, scenario_id, stage, reason],
    ).fetchall()
    return bool(rows[0][0])


def record_failure(
    con: duckdb.DuckDBPyConnection, run_id: str, scenario_id: str, stage: str, reason: str
) -> bool:
    """Record that `scenario_id` failed at `stage`; False when that failure was already recorded.

    The driver records failures inside their unit's transaction (`write_unit`); inside an open
    `transaction` this joins it too.
    """
    with transaction(con, f"failure:{run_id}:{scenario_id}"):
        return _insert_failure(con, run_id, scenario_id, stage, reason)
