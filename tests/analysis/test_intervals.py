"""Interval rules against scipy, and a small coverage simulation."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy import stats

from analysis.bootstrap import draw_counts, fixed_run_ratio
from analysis.intervals import linear_quantiles, percentile_bounds, seed_t_bounds


def test_seed_t_matches_scipy_t_interval_with_n_minus_1_df():
    effects = np.array([-0.24, -0.07, 0.05, 0.12, 0.03, -0.04])
    bounds = seed_t_bounds(effects)
    lo, hi = stats.t.interval(0.95, df=5, loc=effects.mean(), scale=stats.sem(effects))
    assert bounds.estimate == pytest.approx(effects.mean())
    assert bounds.lo == pytest.approx(lo, abs=1e-12)
    assert bounds.hi == pytest.approx(hi, abs=1e-12)


def test_seed_t_needs_two_runs():
    with pytest.raises(ValueError, match="at least two runs"):
        seed_t_bounds(np.array([1.0]))


def test_percentile_matches_scipy_bootstrap_percentile_on_the_fixed_run_case():
    x = np.random.default_rng(0).normal(size=25)
    n_resamples = 999
    ours_counts = draw_counts(np.random.default_rng(123), x.size, n_resamples)
    reps = fixed_run_ratio(x[None], np.ones((1, x.size)), ours_counts, dtype=np.float64)[0]
    ours = percentile_bounds(np.array([x.mean()]), reps[None])
    theirs = stats.bootstrap(
        (x,), np.mean, n_resamples=n_resamples, method="percentile", rng=np.random.default_rng(123)
    ).confidence_interval
    # Same generator, same index draws: the same replicates, hence the same interval.
    assert ours.lo[0] == pytest.approx(theirs.low, abs=1e-10)
    assert ours.hi[0] == pytest.approx(theirs.high, abs=1e-10)


def test_percentile_uses_linear_interpolation():
    reps = np.arange(11, dtype=float)[None]  # quantile 0.025 of 0..10 is 0.25 under linear interpolation
    bounds = percentile_bounds(np.array([5.0]), reps)
    assert bounds.lo[0] == pytest.approx(0.25)
    assert bounds.hi[0] == pytest.approx(9.75)


def test_fixed_run_interval_covers_a_known_mean_at_about_the_nominal_rate():
    rng = np.random.default_rng(20290728)
    n_datasets, n_scen = 400, 40
    data = rng.normal(loc=1.5, scale=2.0, size=(n_datasets, n_scen))
    counts = draw_counts(rng, n_scen, 1000)  # one count matrix serves every dataset (rows)
    reps = fixed_run_ratio(data, np.ones_like(data), counts)
    bounds = percentile_bounds(data.mean(axis=1), reps)
    coverage = np.mean((bounds.lo <= 1.5) & (1.5 <= bounds.hi))
    assert 0.89 <= coverage <= 0.99


def test_seed_t_interval_covers_at_the_nominal_rate_for_normal_effects():
    effects = np.random.default_rng(1).normal(loc=-0.3, scale=0.2, size=(2000, 6))
    bounds = seed_t_bounds(effects)
    coverage = np.mean((bounds.lo <= -0.3) & (-0.3 <= bounds.hi))
    assert 0.93 <= coverage <= 0.97


@settings(max_examples=60, deadline=None)
@given(
    arrays(np.float64, st.tuples(st.integers(1, 4), st.integers(1, 40)),
           elements=st.one_of(st.floats(-1e3, 1e3), st.just(np.nan))),
    st.floats(0.0, 1.0),
)  # fmt: skip
def test_linear_quantiles_equal_numpy_nanquantile(values, q):
    (ours,) = linear_quantiles(values, (q,))
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN rows
        reference = np.nanquantile(values, q, axis=-1, method="linear")
    np.testing.assert_allclose(ours, reference, rtol=1e-12, atol=1e-12, equal_nan=True)
