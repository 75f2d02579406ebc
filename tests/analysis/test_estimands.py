"""Ratio estimands: point estimates, row layout and pooled rates on arrays."""

from __future__ import annotations

import numpy as np
import pytest

from analysis.estimands import METHODS, draw_resamples, ratio_intervals
from analysis.intervals import seed_t_bounds
from tests.analysis.conftest import make_axes


def test_rows_hold_every_method_level_with_the_right_estimates():
    axes = make_axes()
    rng = np.random.default_rng(0)
    shape = (len(axes.setting_ids), len(axes.run_ids), len(axes.scenario_ids))
    x = rng.normal(size=shape)
    present = np.ones(shape)
    res = draw_resamples(axes, 200, seed=9)
    rows = ratio_intervals("regret_diff", x, present, axes.setting_ids, axes, res, pooled=True)
    assert set(rows["method"]) == set(METHODS)
    k = len(axes.setting_ids)
    per_method = dict(rows.group_by("method").len().iter_rows())
    assert per_method == {"fixed_run": k * 6, "crossed": k * 3, "stratified": k * 3, "seed_t": k * 2}
    run = rows.filter(
        (rows["method"] == "fixed_run")
        & (rows["run_id"] == "n1000-s1")
        & (rows["setting_id"] == axes.setting_ids[0])
    )
    assert run["estimate"][0] == pytest.approx(x[0, 1].mean())
    crossed = rows.filter(
        (rows["method"] == "crossed")
        & (rows["train_size"] == 5000)
        & (rows["setting_id"] == axes.setting_ids[2])
    )
    assert crossed["estimate"][0] == pytest.approx(x[2, 3:].mean())
    seed_t = rows.filter(
        (rows["method"] == "seed_t")
        & (rows["train_size"] == 1000)
        & (rows["setting_id"] == axes.setting_ids[0])
    )
    expected = seed_t_bounds(x[0, :3].mean(axis=1))
    assert (seed_t["lo"][0], seed_t["hi"][0]) == pytest.approx((expected.lo, expected.hi))
    assert (rows["lo"] <= rows["estimate"]).all() and (rows["estimate"] <= rows["hi"]).all()


def test_pooled_rate_is_total_changed_over_total_routes():
    axes = make_axes()
    rng = np.random.default_rng(1)
    shape = (1, len(axes.run_ids), len(axes.scenario_ids))
    routes = rng.integers(1, 4, size=shape).astype(float)
    changed = np.minimum(routes, rng.integers(0, 2, size=shape))
    res = draw_resamples(axes, 100)
    rows = ratio_intervals("selection_change_rate", changed, routes, axes.setting_ids[:1], axes, res,
                           methods=("crossed",), pooled=True)  # fmt: skip
    pooled = rows.filter(rows["train_size"].is_null())
    assert pooled["estimate"][0] == pytest.approx(changed.sum() / routes.sum())


def test_missing_cells_are_excluded_from_means():
    axes = make_axes()
    shape = (1, len(axes.run_ids), len(axes.scenario_ids))
    x = np.ones(shape)
    present = np.ones(shape)
    x[0, 0, 0], present[0, 0, 0] = 0.0, 0.0  # a failed scenario in run 0 carries no value
    rows = ratio_intervals(
        "m", x, present, axes.setting_ids[:1], axes, draw_resamples(axes, 50), methods=("fixed_run",)
    )
    assert np.allclose(rows["estimate"].to_numpy(), 1.0)


def test_same_seed_gives_identical_rows_and_unknown_method_is_refused():
    axes = make_axes()
    x = np.random.default_rng(2).normal(size=(2, 6, 8))
    a = ratio_intervals("m", x, np.ones_like(x), axes.setting_ids[:2], axes, draw_resamples(axes, 80, 5))
    b = ratio_intervals("m", x, np.ones_like(x), axes.setting_ids[:2], axes, draw_resamples(axes, 80, 5))
    assert a.equals(b)
    with pytest.raises(ValueError, match="unknown interval methods"):
        ratio_intervals(
            "m", x, np.ones_like(x), axes.setting_ids[:2], axes, draw_resamples(axes, 8), methods=("bca",)
        )
