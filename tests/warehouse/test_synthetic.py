"""The synthetic warehouse is well formed: strata mix, route and candidate counts, fallbacks, subsets."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tests.warehouse.conftest import small_settings
from warehouse.connection import connect
from warehouse.synthetic import STRATA, build_synthetic_warehouse, conditioned_weights, stratum_counts


def test_stratum_counts_follow_the_paper_mix() -> None:
    assert stratum_counts(1400).tolist() == [count for _, count, _ in STRATA]
    small = stratum_counts(18)
    assert small.sum() == 18 and (small >= 1).all()


def test_synthetic_shapes(synthetic_con) -> None:
    routes = synthetic_con.execute("select min(n_routes), max(n_routes) from scenarios").fetchall()[0]
    cands = synthetic_con.execute("select min(n_candidates), max(n_candidates) from routes").fetchall()[0]
    assert 1 <= routes[0] and routes[1] <= 4
    assert 2 <= cands[0] and cands[1] <= 8
    assert synthetic_con.execute("select count(distinct stratum) from scenarios").fetchall()[0][0] == len(
        STRATA
    )
    assert synthetic_con.execute("select count(*) from runs").fetchall()[0][0] == 4
    assert synthetic_con.execute("select count(*) from settings").fetchall()[0][0] == len(small_settings())


def test_rebuilding_adds_nothing(synthetic_path: Path, tmp_path: Path) -> None:
    settings = small_settings()[:2]
    path = build_synthetic_warehouse(
        tmp_path / "s.duckdb", n_runs_per_size=1, n_scenarios=6, settings=settings
    )
    con = connect(path)
    before = con.execute("select count(*) from route_decisions").fetchall()
    con.close()
    build_synthetic_warehouse(path, n_runs_per_size=1, n_scenarios=6, settings=settings)
    con = connect(path, read_only=True)
    assert con.execute("select count(*) from route_decisions").fetchall() == before
    con.close()


def test_conditioned_weights_sum_to_one() -> None:
    rng = np.random.default_rng(0)
    p = rng.dirichlet(np.ones(6), 20)
    w = conditioned_weights(
        p, rng.uniform(0, 30, (20, 6)), np.array([0.05, 1.0, 16.0]), np.array([0.0, 0.5, 1.0])
    )
    np.testing.assert_allclose(w.sum(axis=-1), 1.0, atol=1e-12)
    np.testing.assert_array_equal(w[0, 0], w[0, 1])  # lambda = 0: control is the joint
