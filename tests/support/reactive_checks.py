"""The check every ingest path shares: reactive outcomes for every candidate, keyed like the recorded.

Used by the demo, `evaluate --av2-root`, external-forecast and Ray-executor tests, so each path that
writes `recorded_outcomes` is seen to write `reactive_outcomes` too
(`ingest.evaluate.scenario_dimension_shard`).
"""

from __future__ import annotations

from pathlib import Path

import duckdb

KEY = "scenario_id, candidate_id, footprint_scale, horizon_s, clearance_reading"


def reactive_outcome_counts(db: Path | str) -> dict[str, int]:
    """Candidates, those without reactive rows, and outcome keys in one kind's table only."""
    con = duckdb.connect(str(db), read_only=True)
    try:

        def one(sql: str) -> int:
            return int(con.execute(sql).fetchall()[0][0])

        return {
            "candidates": one("select count(*) from candidates"),
            "without_reactive": one(
                "select count(*) from candidates c "
                "anti join reactive_outcomes r using (scenario_id, candidate_id)"
            ),
            "recorded_only": one(
                f"select count(*) from (select {KEY} from recorded_outcomes "
                f"except select {KEY} from reactive_outcomes)"
            ),
            "reactive_only": one(
                f"select count(*) from (select {KEY} from reactive_outcomes "
                f"except select {KEY} from recorded_outcomes)"
            ),
            "negative_regret": one("select count(*) from reactive_outcomes where regret < 0"),
        }
    finally:
        con.close()


def rules(db: Path | str) -> set[str]:
    """The reactive rules the warehouse's outcomes were scored under."""
    con = duckdb.connect(str(db), read_only=True)
    try:
        return {r[0] for r in con.execute("select distinct rule from reactive_outcomes").fetchall()}
    finally:
        con.close()


def assert_reactive_outcomes_complete(db: Path | str, rule: str | None = None) -> None:
    """Every candidate has reactive outcomes at every key of its recorded ones (and no others)."""
    counts = reactive_outcome_counts(db)
    assert counts["candidates"] > 0, counts
    assert {k: v for k, v in counts.items() if k != "candidates"} == {
        "without_reactive": 0, "recorded_only": 0, "reactive_only": 0, "negative_regret": 0,
    }, counts  # fmt: skip
    if rule is not None:
        assert rules(db) == {rule}
