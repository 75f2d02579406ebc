"""The analysis at the paper's scale: build benchmark warehouses once, then time and measure every command.

    python benchmarks/bench_scale.py                 # build what is missing, then `growth`
    python benchmarks/bench_scale.py build [--out DIR] [--sizes paper]
    python benchmarks/bench_scale.py growth [--out DIR] [--sizes 1x 4x 16x paper] [--only matching ...]

`build` writes warehouses of 12 runs (training sizes 1,000 / 5,000 x six seeds) over the synthetic
world without training: each run's forecasts are deterministic stand-ins derived from the recorded
futures (`benchmarks/scale_forecasts.py`), evaluated through the external-forecast path of
`pairing evaluate` (`benchmarks/scale_store.py`). Stores: 1x = the demo's size (6 runs x 190
scenarios), 4x, 16x, and paper = 12 runs x (300 support-development + 1,400 evaluation). Cached under
`--out` (default `benchmarks/.cache/scale`, or `$PAIRING_SCALE_CACHE`); resumable.

`growth` runs each command as a subprocess under `/usr/bin/time -v` on every store: `pairing
evaluate` per scenario-run (from the build), every `python -m analysis.X`, `analysis.tables` with
B = 10,000, `python -m figures`, and the README's five ad hoc SQL questions (`sql/queries/adhoc_*.sql`).
It prints a table with the growth exponent of time and peak memory against scenario-runs (the
least-squares slope in log-log) and writes `growth.json` and `growth.md` to the cache folder.
Run the build under `nice -n 10` on a shared machine.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the repository root, for `benchmarks.*`

from benchmarks.scale_measure import measure, repo_env  # noqa: E402
from benchmarks.scale_store import (  # noqa: E402
    REPO,
    STORES,
    StoreSpec,
    build_record,
    build_store,
    db_path,
    default_cache,
    is_built,
    store_dir,
)

ANALYSIS_MODULES = (
    "funnel", "effects", "concentration", "sweeps", "matching", "sanity",
    "qualitative", "description", "design", "variance",
)  # fmt: skip
REPLICATES = 10_000
GIB = 2**30
# The targets at the paper's size (2 cores, 24 GiB).
TARGET_ANALYSIS_S, TARGET_ANALYSIS_GIB = 10.0, 4.0
TARGET_TABLES_S = 10.0
TARGET_FIGURES_S = 120.0
TARGET_SQL_S = 1.0
TARGET_TIME_EXPONENT, TARGET_MEMORY_EXPONENT = 1.1, 0.3


def adhoc_queries() -> list[Path]:
    """The README's five ad hoc questions."""
    return sorted((REPO / "sql" / "queries").glob("adhoc_*.sql"))


def commands(cache: Path, spec: StoreSpec) -> dict[str, list[str]]:
    """Every measured command of one store, by name."""
    db = str(db_path(cache, spec))
    out = store_dir(cache, spec)
    py = sys.executable
    cmds = {f"analysis.{m}": [py, "-m", f"analysis.{m}", "--db", db] for m in ANALYSIS_MODULES}
    cmds["analysis.tables"] = [
        py, "-m", "analysis.tables", "--db", db, "--out", str(out / "bench-tables"),
        "--replicates", str(REPLICATES),
    ]  # fmt: skip
    cmds["figures"] = [py, "-m", "figures", "--db", db, "--out", str(out / "bench-figures")]
    for q in adhoc_queries():
        cmds[f"sql:{q.stem}"] = [py, str(REPO / "benchmarks" / "scale_sql.py"), db, str(q)]
    return cmds


OPEN_WRITABLE = "import sys; from warehouse.connection import connect; connect(sys.argv[1]).close()"


def evaluate_row(cache: Path, spec: StoreSpec) -> dict:
    """`pairing evaluate` per scenario-run from the build record, and the largest peak RSS.

    The median over runs after the first: the first also writes every scenario's run-independent rows.
    """
    runs = list(build_record(cache, spec)["runs"].values())
    later = [r for r in runs if not r["first"]] or runs
    per = statistics.median(r["wall_s"] / r["scenarios"] for r in later)
    first = [r for r in runs if r["first"]]
    return {
        "status": "ok",
        "wall_s": per,
        "first_run_per_scenario_run_s": first[0]["wall_s"] / first[0]["scenarios"] if first else None,
        "max_rss_bytes": max(r["max_rss_bytes"] for r in runs),
        "tree_rss_bytes": max(r["tree_rss_bytes"] for r in runs),
    }


def measure_store(
    cache: Path, spec: StoreSpec, only: list[str] | None, skip: set[str], timeout_s: float, mem_cap: int
) -> dict[str, dict]:
    """Every command on one store (those in `skip` failed on a smaller store and are not rerun)."""
    out: dict[str, dict] = {"pairing evaluate (per scenario-run)": evaluate_row(cache, spec)}
    logs = store_dir(cache, spec) / "logs"
    logs.mkdir(exist_ok=True)
    # A store built by an older checkout is migrated (and its marts refreshed) by one writable open,
    # as `warehouse.connection.connect` does; timed, and a no-op on a current store.
    opened = measure(
        [sys.executable, "-c", OPEN_WRITABLE,
         str(db_path(cache, spec))],
        cwd=REPO, env=repo_env(REPO), timeout_s=timeout_s, mem_cap_bytes=mem_cap,
        log_path=logs / "growth-open-writable.log",
    )  # fmt: skip
    out["open writable (migrate, refresh marts)"] = opened.as_dict()
    if opened.status != "ok":
        raise RuntimeError(f"store {spec.name}: opening {db_path(cache, spec)} failed: {opened.stdout_tail}")
    for name, argv in commands(cache, spec).items():
        if only and not any(o in name for o in only):
            continue
        if name in skip:
            out[name] = {"status": "skipped: failed on a smaller store"}
            continue
        m = measure(argv, cwd=REPO, env=repo_env(REPO), timeout_s=timeout_s, mem_cap_bytes=mem_cap,
                    log_path=logs / f"growth-{name.replace(':', '-')}.log")  # fmt: skip
        row = m.as_dict()
        if name.startswith("sql:") and m.status == "ok":
            timing = json.loads(m.stdout_tail.strip().splitlines()[-1])
            row["query_cold_s"] = timing["query_s"][0]
            row["query_warm_s"] = min(timing["query_s"])
            row["rows"] = timing["rows"]
        print(f"  {spec.name:>5} {name:<40} {_cell(row)}", flush=True)
        out[name] = row
    return out


def _seconds(row: dict) -> float | None:
    if row.get("status") != "ok":
        return None
    return row.get("query_cold_s", row["wall_s"])


def _cell(row: dict) -> str:
    if row.get("status") != "ok":
        return row.get("status", "-")
    s = _seconds(row)
    t = f"{s * 1e3:.0f} ms" if s is not None and s < 1 else f"{s:.1f} s"
    return f"{t} / {row['max_rss_bytes'] / GIB:.2f} GiB"


def exponent(xs: list[float], ys: list[float]) -> float | None:
    """Least-squares slope of log(y) on log(x); None with fewer than two points."""
    pts = [(math.log(x), math.log(y)) for x, y in zip(xs, ys, strict=True) if x > 0 and y and y > 0]
    if len(pts) < 2:
        return None
    mx = sum(p[0] for p in pts) / len(pts)
    my = sum(p[1] for p in pts) / len(pts)
    sxx = sum((p[0] - mx) ** 2 for p in pts)
    return sum((p[0] - mx) * (p[1] - my) for p in pts) / sxx if sxx else None


def _target(name: str) -> tuple[float | None, float | None]:
    """(seconds, GiB) the issue asks for at the paper's size; None where it sets none."""
    if name == "analysis.tables":
        return TARGET_TABLES_S, TARGET_ANALYSIS_GIB
    if name.startswith("analysis."):
        return TARGET_ANALYSIS_S, TARGET_ANALYSIS_GIB
    if name == "figures":
        return TARGET_FIGURES_S, None
    if name.startswith("sql:"):
        return TARGET_SQL_S, None
    return None, None


def summarize(results: dict[str, dict[str, dict]], sizes: list[str]) -> tuple[list[dict], str]:
    """Rows with exponents and target verdicts, and the Markdown table."""
    names = list(dict.fromkeys(n for s in sizes for n in results.get(s, {})))
    rows = []
    for name in names:
        cells = {s: results.get(s, {}).get(name, {"status": "-"}) for s in sizes}
        ok = [s for s in sizes if cells[s].get("status") == "ok"]
        xs = [float(STORES[s].scenario_runs) for s in ok]
        t_exp = exponent(xs, [_seconds(cells[s]) for s in ok])
        m_exp = exponent(xs, [float(cells[s]["max_rss_bytes"]) for s in ok])
        t_target, m_target = _target(name)
        largest = sizes[-1]
        verdict = "-"
        if t_target is not None:
            c = cells[largest]
            if c.get("status") != "ok":
                verdict = f"miss ({c.get('status')})"
            else:
                s, gib = _seconds(c), c["max_rss_bytes"] / GIB
                misses = []
                if s > t_target:
                    misses.append(f"{s / t_target:.1f}x the time")
                if m_target is not None and gib > m_target:
                    misses.append(f"{gib / m_target:.1f}x the memory")
                verdict = "meets" if not misses else "miss: " + ", ".join(misses)
        rows.append({
            "command": name, "cells": cells, "time_exponent": t_exp, "memory_exponent": m_exp,
            "target_s": t_target, "target_gib": m_target, f"verdict_at_{largest}": verdict,
        })  # fmt: skip
    head = ["command", *(f"{s} ({STORES[s].scenario_runs:,} scenario-runs)" for s in sizes),
            "time exp.", "memory exp.", f"target at {sizes[-1]}"]  # fmt: skip
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        t, m = r["time_exponent"], r["memory_exponent"]
        target = "-" if r["target_s"] is None else (
            f"<= {r['target_s']:g} s"
            + (f", {r['target_gib']:g} GiB" if r["target_gib"] else "")
        )  # fmt: skip
        lines.append("| " + " | ".join([
            f"`{r['command']}`", *(_cell(r["cells"][s]) for s in sizes),
            "-" if t is None else f"{t:.2f}", "-" if m is None else f"{m:.2f}",
            f"{target}: {r[f'verdict_at_{sizes[-1]}']}" if r["target_s"] is not None else "-",
        ]) + " |")  # fmt: skip
    note = (
        f"\nTime: wall seconds of the command as a subprocess (the SQL rows: the query's first execute + "
        f"fetchall on a fresh read-only connection); memory: peak RSS of its largest process "
        f"(/usr/bin/time -v). Exponents: least-squares slope of log time / log peak RSS against log "
        f"scenario-runs (targets <= {TARGET_TIME_EXPONENT} and <= {TARGET_MEMORY_EXPONENT}).\n"
    )
    return rows, "\n".join(lines) + "\n" + note


def cmd_build(cache: Path, sizes: list[str], workers: int) -> None:
    """Build (or finish) the named stores and print their size and build time."""
    for name in sizes:
        spec = STORES[name]
        record = build_store(cache, spec, workers=workers)
        mib = record["db_bytes"] / 2**20
        print(
            f"store {name}: {len(spec.runs)} runs x ({spec.n_support_dev} + {spec.n_evaluation}) scenarios, "
            f"{db_path(cache, spec)}: {mib:,.1f} MiB ({record['db_bytes'] / spec.scenario_runs / 1024:.1f} "
            f"KiB per scenario-run); evaluation {record['evaluate_s'] / 60:.1f} min, build "
            f"{record.get('build_wall_s', 0.0) / 60:.1f} min in all"
        )


def cmd_growth(cache: Path, sizes: list[str], only: list[str] | None, timeout_s: float, mem_cap: int,
               workers: int) -> None:  # fmt: skip
    """Build missing stores, measure every command on each, print and write the table."""
    for name in sizes:
        if not is_built(cache, STORES[name]):
            cmd_build(cache, [name], workers)
    path = cache / "growth.json"
    results: dict[str, dict[str, dict]] = {}
    if only and path.exists():  # a partial rerun keeps the other commands' last measurements
        results = json.loads(path.read_text()).get("results", {})
    failed: set[str] = set()
    for name in sizes:
        fresh = measure_store(cache, STORES[name], only, failed, timeout_s, mem_cap)
        results.setdefault(name, {}).update(fresh)
        failed |= {n for n, r in fresh.items() if r.get("status", "").startswith("killed")}
        path.write_text(json.dumps({"sizes": sizes, "results": results}, indent=1))
    rows, table = summarize(results, sizes)
    sizes_info = {s: {"runs": len(STORES[s].runs), "scenarios_per_run": STORES[s].n_support_dev
                      + STORES[s].n_evaluation, "scenario_runs": STORES[s].scenario_runs,
                      "db_bytes": build_record(cache, STORES[s]).get("db_bytes")} for s in sizes}  # fmt: skip
    path.write_text(json.dumps({"sizes": sizes, "stores": sizes_info, "results": results, "rows": rows},
                               indent=1, default=str))  # fmt: skip
    (cache / "growth.md").write_text(table)
    print(table)
    print(f"written: {path} and {cache / 'growth.md'}")


def main() -> None:
    """Parse the subcommand; no subcommand = build what is missing, then growth."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("command", nargs="?", choices=("build", "growth"), default=None)
    p.add_argument("--out", type=Path, default=None, help="cache folder of the stores (default %(default)s)")
    p.add_argument("--sizes", nargs="+", choices=list(STORES), default=None)
    p.add_argument("--only", nargs="+", help="growth: measure only commands whose name contains one of these")
    p.add_argument("--timeout", type=float, default=1200.0, help="growth: seconds per command")
    p.add_argument("--mem-cap-gib", type=float, default=12.0, help="growth: stop a command above this RSS")
    p.add_argument("--workers", type=int, default=2, help="build: evaluation worker processes")
    args = p.parse_args()
    cache = (args.out or default_cache()).resolve()
    cache.mkdir(parents=True, exist_ok=True)
    if args.command == "build":
        cmd_build(cache, args.sizes or ["paper"], args.workers)
        return
    cmd_growth(cache, args.sizes or list(STORES), args.only, args.timeout, int(args.mem_cap_gib * GIB),
               args.workers)  # fmt: skip


if __name__ == "__main__":
    main()
