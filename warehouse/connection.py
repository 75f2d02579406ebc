"""Opening `results.duckdb`: writable connections are migrated, read-only ones are checked.

Before a connection is handed out the file is checked, and refused with one `WarehouseError` line,
when it is not a DuckDB file, cannot be written (file or folder permission), is locked by another
process (its PID and program, from DuckDB's lock message), or is a DuckDB database of another schema
(tables but no `schema_version`, or migrations this package does not have). An existing file is
probed read-only first, so nothing, not even a write-ahead-log replay, is written into a database
that is not a warehouse. `check_warehouse` runs the same checks without opening a connection to keep,
so a command can refuse a bad `--db` before it loads any data.
"""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path

import duckdb

from warehouse.errors import MissingWarehouseError, WarehouseError
from warehouse.marts import ensure_marts
from warehouse.migrations import SCHEMA_VERSION, current_version, migrate, migration_files

IN_MEMORY = ":memory:"
# The progress bar writes to the terminal from inside queries; pipelines and tests want it off.
_CONFIG: dict[str, str | bool | int | float | list[str]] = {}
# Every DuckDB database file carries "DUCK" at bytes 8..11 (after an 8-byte checksum).
_MAGIC_OFFSET, _MAGIC = 8, b"DUCK"
_LOCK_HOLDER = re.compile(r"Conflicting lock is held in (?P<program>.*?) \(PID (?P<pid>\d+)\)")


class _OpenInThisProcess(WarehouseError):
    """The file is already open in this process with other settings (DuckDB shares one instance)."""


def _check_file(target: Path, writable: bool) -> None:
    """The checks that need no DuckDB: a folder, another file format, write permission."""
    if target.is_dir():
        raise WarehouseError(f"{target} is a folder, not a DuckDB warehouse file")
    if target.exists():
        try:
            with target.open("rb") as handle:
                head = handle.read(_MAGIC_OFFSET + len(_MAGIC))
        except OSError as exc:
            raise WarehouseError(f"{target} cannot be read ({exc.strerror})") from None
        if head[_MAGIC_OFFSET:] != _MAGIC:
            raise WarehouseError(
                f"{target} is not a DuckDB database file; pass a new path or an existing warehouse as --db"
            )
        if writable:
            mode = stat.S_IMODE(target.stat().st_mode)
            if not os.access(target, os.W_OK) or not mode & 0o222:
                raise WarehouseError(
                    f"{target} is read-only (file permission {mode:o}); make it writable or pass another --db"
                )
            if not os.access(target.parent, os.W_OK | os.X_OK):
                raise WarehouseError(
                    f"{target}: its folder {target.parent} is read-only "
                    "(DuckDB writes its log beside the file)"
                )
        return
    if writable:
        folder = target.parent
        while not folder.exists() and folder != folder.parent:
            folder = folder.parent
        if not folder.is_dir() or not os.access(folder, os.W_OK | os.X_OK):
            raise WarehouseError(f"cannot create warehouse {target}: {folder} is not a writable folder")


def _open(target: Path, read_only: bool) -> duckdb.DuckDBPyConnection:
    """`duckdb.connect` with its errors as one-line `WarehouseError`s (lock holder named)."""
    try:
        con = duckdb.connect(str(target), read_only=read_only, config=_CONFIG)
    except duckdb.ConnectionException as exc:
        if "different configuration" in str(exc):
            raise _OpenInThisProcess(f"{target} is already open in this process in another mode") from None
        raise WarehouseError(f"cannot open warehouse {target}: {exc}") from None
    except duckdb.Error as exc:
        text = str(exc)
        holder = _LOCK_HOLDER.search(text)
        if holder:
            process = f"PID {holder['pid']} ({holder['program']})"
            raise WarehouseError(
                f"warehouse {target} is locked by another process: {process}; "
                "wait for it to finish or pass another --db"
            ) from None
        if "could not set lock" in text.lower():
            raise WarehouseError(f"warehouse {target} is locked by another process ({text})") from None
        raise WarehouseError(f"cannot open warehouse {target}: {text}") from None
    con.execute("set enable_progress_bar = false")
    return con


def check_schema(con: duckdb.DuckDBPyConnection, where: str) -> int:
    """The warehouse schema version of an open database (0: empty), refusing a foreign or newer one.

    Raises:
        WarehouseError: tables or views but no `schema_version` table, `schema_version` rows that
            are not this package's migrations, or a version newer than `SCHEMA_VERSION`.
    """
    objects = con.execute(
        "select table_name from duckdb_tables() where not internal and database_name = current_database() "
        "union all "
        "select view_name from duckdb_views() where not internal and database_name = current_database()"
    ).fetchall()
    names = sorted({str(r[0]) for r in objects})
    if not names:
        return 0
    if "schema_version" not in names:
        shown = ", ".join(names[:5]) + (", ..." if len(names) > 5 else "")
        raise WarehouseError(
            f"{where} is a DuckDB database of another schema (tables {shown}; no schema_version); "
            "refusing to write into it: pass a new path as --db"
        )
    try:
        applied = con.execute("select version, name from schema_version order by version").fetchall()
    except duckdb.Error:
        raise WarehouseError(
            f"{where} has a schema_version table of another schema (no version/name columns); "
            "refusing to write into it: pass a new path as --db"
        ) from None
    version = max((int(v) for v, _ in applied), default=0)
    if version > SCHEMA_VERSION:
        raise WarehouseError(
            f"warehouse {where} is at schema version {version} but this code knows only {SCHEMA_VERSION}; "
            "use the newer pairing-study that wrote it, or pass another --db"
        )
    ours = {number: name for number, name, _ in migration_files()}
    foreign = [f"{v} {n}" for v, n in applied if ours.get(int(v)) != n]
    if foreign:
        raise WarehouseError(
            f"{where} is a DuckDB database of another schema (schema_version lists {', '.join(foreign)}, "
            "not migrations of this package); refusing to write into it: pass a new path as --db"
        )
    return version


def _probe(target: Path) -> int | None:
    """Schema version of an existing file, read-only so that nothing is written; None: open here."""
    try:
        con = _open(target, read_only=True)
    except _OpenInThisProcess:
        return None  # checked when this process opened it
    try:
        return check_schema(con, str(target))
    finally:
        con.close()


def check_warehouse(path: Path | str) -> int:
    """Refuse a `--db` that cannot become this study's warehouse, before any work; nothing is written.

    Returns:
        The schema version found: 0 for a file still to be created (or an empty database), else the
        warehouse's version (older ones are migrated when opened writable).

    Raises:
        WarehouseError: a folder or a non-DuckDB file, a read-only file or folder, a file locked by
            another process (the message names the process), or a DuckDB database of another schema.
    """
    target = str(path)
    if target == IN_MEMORY:
        return 0
    file = Path(target)
    _check_file(file, writable=True)
    if not file.exists():
        return 0
    version = _probe(file)
    return SCHEMA_VERSION if version is None else version


def connect(path: Path | str, read_only: bool = False) -> duckdb.DuckDBPyConnection:
    """Connection to the warehouse at `path` (':memory:' for a throwaway one).

    Writable: the file is created if needed, migrated to `SCHEMA_VERSION` and its stale marts rebuilt
    from their views (`warehouse.marts.ensure_marts`). Read-only: the file
    must exist and already be at `SCHEMA_VERSION` (open it writable once to migrate). Either way a
    file that `check_warehouse` refuses raises `WarehouseError` before anything is written.
    """
    target = str(path)
    if read_only:
        if target == IN_MEMORY:
            raise WarehouseError("a read-only in-memory warehouse would be empty; open it writable")
        if not Path(target).is_file():
            raise MissingWarehouseError(f"no warehouse at {target}: run `pairing evaluate` to create it")
        _check_file(Path(target), writable=False)
        con = _open(Path(target), read_only=True)
        try:
            check_schema(con, target)
            version = current_version(con)
        except WarehouseError:
            con.close()
            raise
        if version != SCHEMA_VERSION:
            con.close()
            raise WarehouseError(
                f"warehouse {target} is at schema version {version}, this code expects {SCHEMA_VERSION}; "
                "open it writable once to migrate"
            )
        return con
    if target == IN_MEMORY:
        con = duckdb.connect(target, config=_CONFIG)
        con.execute("set enable_progress_bar = false")
        migrate(con)
        ensure_marts(con)
        return con
    check_warehouse(target)
    Path(target).parent.mkdir(parents=True, exist_ok=True)
    con = _open(Path(target), read_only=False)
    try:
        check_schema(con, target)  # again: another process may have changed it since the probe
        migrate(con)
        ensure_marts(con)  # a changed view, or a warehouse from before the marts: rebuilt once
    except BaseException:
        con.close()
        raise
    return con
