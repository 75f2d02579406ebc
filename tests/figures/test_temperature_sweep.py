"""Figure 5: regret contrast and N_eff of both arms at every lambda = 1 tau, per training size."""

from __future__ import annotations

import pytest

from figures.query import open_warehouse
from figures.temperature_sweep import query_temperature_sweep, temperature_sweep_chart


@pytest.fixture(scope="module")
def sweep(synthetic_db):
    with open_warehouse(synthetic_db) as con:
        n_taus = con.sql(
            "select count(distinct tau_m) from settings where coupling_lambda = 1 and footprint_scale = 1 "
            "and horizon_s = 6 and kind in ('grid', 'matching')"
        ).fetchall()[0][0]
        return query_temperature_sweep(con), n_taus


def test_one_regret_row_per_size_and_tau(sweep) -> None:
    frames, n_taus = sweep
    assert frames.regret.height == 2 * n_taus
    assert frames.regret["lo"].is_null().all()  # the synthetic warehouse holds no intervals


def test_neff_has_both_arms_within_one_and_six(sweep) -> None:
    frames, n_taus = sweep
    assert frames.neff.group_by("arm").len().sort("arm")["len"].to_list() == [2 * n_taus, 2 * n_taus]
    assert frames.neff["neff"].is_between(1.0, 6.0).all()


def test_seed_t_intervals_are_joined_when_stored(handmade_db) -> None:
    with open_warehouse(handmade_db) as con:
        frames = query_temperature_sweep(con)
    assert frames.regret["method"].to_list() == ["seed_t"] * frames.regret.height
    spec = temperature_sweep_chart(frames).to_dict()
    assert "seed-t" in str(spec)


def test_chart_data_holds_both_frames(sweep) -> None:
    frames, _ = sweep
    datasets = temperature_sweep_chart(frames).to_dict()["datasets"].values()
    assert sorted(len(rows) for rows in datasets) == sorted([frames.regret.height, frames.neff.height])
