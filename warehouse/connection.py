"""Opening `results.duckdb`: writable connections are migrated, read-only ones are checked."""

from __future__ import annotations

from pathlib import Path

import duckdb

from warehouse.errors import MissingWarehouseError, WarehouseError
from warehouse.migrations import SCHEMA_VERSION, current_version, migrate

IN_MEMORY = ":memory:"
# The progress bar writes to the terminal from inside queries; pipelines and tests want it off.
_CONFIG: dict[str, str] = {}


def connect(path: Path | str, read_only: bool = False) -> duckdb.DuckDBPyConnection:
    """Connection to the warehouse at `path` (':memory:' for a throwaway one).

    Writable: the file is created if needed and migrated to `SCHEMA_VERSION`. Read-only: the file
    must exist and already be at `SCHEMA_VERSION` (open it writable once to migrate).
    """
    target = str(path)
    if read_only:
        if target == IN_MEMORY:
            raise WarehouseError("a read-only in-memory warehouse would be empty; open it writable")
        if not Path(target).is_file():
            raise MissingWarehouseError(f"no warehouse at {target}: run `pairing evaluate` to create it")
        con = duckdb.connect(target, read_only=True, config=_CONFIG)
        con.execute("set enable_progress_bar = false")
        version = current_version(con)
        if version != SCHEMA_VERSION:
            con.close()
            raise WarehouseError(
                f"warehouse {target} is at schema version {version}, this code expects {SCHEMA_VERSION}; "
                "open it writable once to migrate"
            )
        return con
    if target != IN_MEMORY:
        Path(target).parent.mkdir(parents=True, exist_ok=True)
    con = duckdb.connect(target, config=_CONFIG)
    con.execute("set enable_progress_bar = false")
    migrate(con)
    return con
