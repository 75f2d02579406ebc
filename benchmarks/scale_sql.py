"""Time one ad hoc SQL file on a warehouse the way the README asks it: a read-only DuckDB connection.

    python benchmarks/scale_sql.py DB QUERY.sql [--repeat 3]

Prints one JSON line: rows returned, connect seconds, and the seconds of each execute + fetchall
(the first run is cold; the best of the repeats is the warm time).
"""

from __future__ import annotations

import argparse
import json
import time

import duckdb


def main() -> None:
    """Connect, run the query `--repeat` times, print the timings."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("db")
    p.add_argument("query")
    p.add_argument("--repeat", type=int, default=3)
    args = p.parse_args()
    sql = open(args.query, encoding="utf-8").read()
    start = time.perf_counter()
    con = duckdb.connect(args.db, read_only=True)
    connect_s = time.perf_counter() - start
    times, n_rows = [], 0
    for _ in range(max(1, args.repeat)):
        start = time.perf_counter()
        n_rows = len(con.execute(sql).fetchall())
        times.append(time.perf_counter() - start)
    con.close()
    print(json.dumps({"rows": n_rows, "connect_s": connect_s, "query_s": times}))


if __name__ == "__main__":
    main()
