"""Figure 3: one point per (training size, tau, lambda); lambda = 0 (the comparator itself) never changes."""

from __future__ import annotations

import polars as pl
import pytest

from figures.pairing_strength import pairing_strength_chart, query_pairing_strength
from figures.query import open_warehouse


@pytest.fixture(scope="module")
def sweep(synthetic_db) -> pl.DataFrame:
    with open_warehouse(synthetic_db) as con:
        return query_pairing_strength(con)


def test_one_row_per_size_tau_and_lambda(sweep: pl.DataFrame) -> None:
    assert sweep.height == 2 * 2 * 5
    assert sweep.select("train_size", "tau_m", "coupling_lambda").is_unique().all()


def test_lambda_zero_changes_nothing(sweep: pl.DataFrame) -> None:
    assert sweep.filter(pl.col("coupling_lambda") == 0.0)["selection_change_rate"].to_list() == [0.0] * 4


def test_rate_is_route_weighted(sweep: pl.DataFrame) -> None:
    assert (sweep["selection_change_rate"] == sweep["n_selection_changed"] / sweep["n_routes"]).all()


def test_chart_holds_every_point(sweep: pl.DataFrame) -> None:
    rows = next(iter(pairing_strength_chart(sweep).to_dict()["datasets"].values()))
    assert len(rows) == sweep.height


def test_every_grid_lambda_is_labelled_exactly(sweep: pl.DataFrame) -> None:
    """The axis names each evaluated lambda as it is (0.25 must not print as 0.3)."""
    from figures.render import render_svg

    svg = render_svg(pairing_strength_chart(sweep).to_dict())
    for label in ("0", "0.25", "0.5", "0.75", "1"):
        assert f">{label}</text>" in svg, label
