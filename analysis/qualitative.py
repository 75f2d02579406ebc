"""One qualitative decision change: the candidate-cost table of the paper.

Rule (documented, deterministic): at the base setting (`settings.is_base`: tau = 1, product control,
unit footprint, 6 s), the route/run with an offline selection change, no fallback, and the largest
absolute difference between the two arms' recorded-trajectory regrets; ties broken by (run_id,
scenario_id, route_id). The table lists the two selected candidates with their acceleration target,
progress, both arms' expected costs (the `candidate_costs` view, weighted with the warehouse's
`planner_config`) and the recorded-traffic cost.

Run as `python -m analysis.qualitative --db results.duckdb [--json]`.
"""

from __future__ import annotations

from dataclasses import dataclass

import duckdb
import polars as pl

from analysis.data import query, query_scenario_run


@dataclass(frozen=True)
class DecisionChange:
    """Which route/run the table shows, and its two candidates."""

    run_id: str
    scenario_id: str
    route_id: str
    setting_id: str
    candidates: pl.DataFrame  # two rows: the joint and the control selections


def base_setting_id(con: duckdb.DuckDBPyConnection) -> str | None:
    """The warehouse's base setting (`settings.is_base`), None when it has none."""
    base = query(con, "analysis_settings").filter(pl.col("is_base"))
    return base["setting_id"][0] if base.height else None


def pick_decision_change(
    con: duckdb.DuckDBPyConnection, setting_id: str | None = None
) -> DecisionChange | None:
    """Apply the rule at `setting_id` (default: the base setting); None without a change off fallback."""
    setting_id = setting_id or base_setting_id(con)
    if setting_id is None:
        return None
    pick = query(con, "analysis_qualitative_pick", {"setting_id": setting_id})
    if pick.height == 0:
        return None
    run_id, scenario_id, route_id = (pick[c][0] for c in ("run_id", "scenario_id", "route_id"))
    costs = query_scenario_run(
        con,
        "analysis_candidate_costs",
        {"setting_id": setting_id, "run_id": run_id, "scenario_id": scenario_id, "route_id": route_id},
    )
    shown = costs.filter(pl.col("selected_joint") | pl.col("selected_control")).sort(
        "accel_target_mps2", descending=True
    )
    if shown.height != 2:
        raise ValueError(
            f"decision change {run_id}/{scenario_id}/{route_id} should show two candidates,"
            f" got {shown.height}"
        )
    return DecisionChange(run_id, scenario_id, route_id, setting_id, shown)


def qualitative_table(change: DecisionChange | None) -> pl.DataFrame:
    """The paper's columns; empty when there is no decision change."""
    columns = ["run_id", "scenario_id", "route_id", "candidate_id", "accel_target_mps2", "progress_m",
               "cost_joint", "cost_control", "recorded_cost",
               "selected_joint", "selected_control"]  # fmt: skip
    if change is None:
        return pl.DataFrame(schema={c: pl.String for c in columns})
    return change.candidates.with_columns(
        pl.lit(change.run_id).alias("run_id"),
        pl.lit(change.scenario_id).alias("scenario_id"),
        pl.lit(change.route_id).alias("route_id"),
    ).select(columns)


def main(argv: list[str] | None = None) -> None:
    """CLI: print the chosen decision change."""
    from analysis.cli import run_query_cli

    def compute(con: duckdb.DuckDBPyConnection) -> pl.DataFrame:
        return qualitative_table(pick_decision_change(con))

    run_query_cli("One qualitative decision change.", compute, argv)


if __name__ == "__main__":
    main()
