"""Small study configs and warehouse reads shared by the end-to-end tests."""

from __future__ import annotations

import re
from pathlib import Path

import duckdb

from ingest.config import packaged_config


def small_config(name: str, path: Path, **values: object) -> Path:
    """Write packaged config `name` to `path` with the given top-level keys set (each must occur once)."""
    text = packaged_config(name).read_text()
    for key, value in values.items():
        text, n = re.subn(rf"(?m)^{key} = .*$", f"{key} = {value}", text)
        assert n == 1, f"{key} occurs {n} times in configs/{name}.toml"
    path.write_text(text)
    return path


def warehouse_rows(db: Path, sql: str, params: list[object] | None = None) -> list[tuple]:
    """All rows of `sql` on a read-only connection to `db`."""
    con = duckdb.connect(str(db), read_only=True)
    try:
        return con.execute(sql, params).fetchall() if params else con.execute(sql).fetchall()
    finally:
        con.close()
