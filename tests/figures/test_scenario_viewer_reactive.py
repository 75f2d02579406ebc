"""Scenario viewer, issue 15: a third panel with recorded traffic and each selection's reactive rollout."""

from __future__ import annotations

import duckdb
import polars as pl
import pytest

from figures.query import open_warehouse
from figures.render import save_chart
from figures.scenario_viewer import TRAFFIC_LAYER, query_decision_changes, scenario_viewer_chart


@pytest.fixture(scope="module")
def changes(warehouse_db):
    with open_warehouse(warehouse_db) as con:
        return query_decision_changes(con, n_views=3)


def _stored(db, sql: str, params: list) -> list[tuple]:
    con = duckdb.connect(str(db), read_only=True)
    try:
        return con.execute(sql, params).fetchall()
    finally:
        con.close()


def test_traffic_points_are_the_recorded_actors_and_the_selections_deviating_ones(
    changes, warehouse_db
) -> None:
    assert changes
    for change in changes:
        pick, traffic = change.pick, change.traffic_points
        assert set(traffic["traffic"].unique().to_list()) <= set(TRAFFIC_LAYER)
        n_actors = _stored(
            warehouse_db, "select n_traffic from scenarios where scenario_id = ?", [pick["scenario_id"]]
        )
        recorded = traffic.filter(pl.col("traffic") == "recorded")
        assert recorded["track_id"].n_unique() == n_actors[0][0]
        assert not traffic["x_m"].is_nan().any()
        for arm in ("joint", "control"):
            rows = _stored(
                warehouse_db,
                "select track_id from reactive_traffic_paths "
                "where scenario_id = ? and candidate_id = ? order by 1",
                [pick["scenario_id"], pick[f"{arm}_candidate_id"]],
            )
            shown = (
                traffic.filter(pl.col("traffic") == f"reactive_{arm}")["track_id"].unique().sort().to_list()
            )
            assert shown == [r[0] for r in rows]


def test_the_viewer_renders_three_panels_with_the_reactive_regrets(changes, tmp_path) -> None:
    chart = scenario_viewer_chart(changes[0])
    spec = chart.to_dict()
    assert len(spec["hconcat"]) == 3
    assert spec["hconcat"][2]["title"].startswith("Traffic: recorded")
    assert "reactive regret joint" in " ".join(spec["title"]["subtitle"])
    paths = save_chart(chart, tmp_path, "viewer", 1.0)
    assert paths["svg"].stat().st_size > 0


def test_without_traffic_points_the_viewer_keeps_two_panels(changes) -> None:
    from dataclasses import replace

    spec = scenario_viewer_chart(replace(changes[0], traffic_points=None)).to_dict()
    assert len(spec["hconcat"]) == 2
