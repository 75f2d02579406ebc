"""SQL files of the warehouse: schema migrations, views and queries, loaded by name."""

from __future__ import annotations

from functools import cache
from pathlib import Path

SQL_ROOT = Path(__file__).resolve().parent


@cache
def load_sql(relative_path: str) -> str:
    """Text of `sql/<relative_path>` (e.g. 'views/route_contrasts.sql'); raises if it is missing."""
    path = SQL_ROOT / relative_path
    if not path.is_file():
        raise FileNotFoundError(f"no SQL file {path}")
    return path.read_text(encoding="utf-8")
