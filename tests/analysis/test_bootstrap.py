"""The vectorized resampling core against brute-force enumeration and plain loops."""

from __future__ import annotations

import itertools
from math import factorial

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from analysis.bootstrap import (
    CrossedDraws,
    crossed_ratio,
    draw_counts,
    draw_crossed,
    draw_stratified_counts,
    fixed_run_ratio,
    pooled_crossed_ratio,
    weighted_sums,
)


def _compositions(n: int):
    """Every multinomial(n, uniform over n) outcome with its probability."""
    for c in itertools.product(range(n + 1), repeat=n):
        if sum(c) == n:
            p = factorial(n) / np.prod([factorial(k) for k in c]) / n**n
            yield np.array(c, dtype=float), p


def _exact_crossed_moments(x: np.ndarray) -> tuple[float, float]:
    """Exact bootstrap mean and variance of the crossed mean over all (seed, scenario) resamples."""
    values, probs = [], []
    for ws, ps in _compositions(x.shape[0]):
        for wj, pj in _compositions(x.shape[1]):
            values.append(ws @ x @ wj / (ws.sum() * wj.sum()))
            probs.append(ps * pj)
    values, probs = np.array(values), np.array(probs)
    assert probs.sum() == pytest.approx(1.0)
    mean = float(probs @ values)
    return mean, float(probs @ (values - mean) ** 2)


def test_counts_rows_sum_to_n_and_do_not_depend_on_seed_reuse():
    counts = draw_counts(np.random.default_rng(1), 7, 2500)
    assert counts.shape == (2500, 7)
    assert (counts.sum(axis=1) == 7).all()
    again = draw_counts(np.random.default_rng(1), 7, 2500)
    np.testing.assert_array_equal(counts, again)


def test_crossed_bootstrap_matches_exact_enumeration_2_seeds_3_scenarios():
    x = np.array([[0.0, 1.0, 5.0], [2.0, -1.0, 3.0]])
    exact_mean, exact_var = _exact_crossed_moments(x)
    draws = draw_crossed(np.random.default_rng(7), 2, 3, 40_000)
    reps = crossed_ratio(x[None], np.ones((1, 2, 3)), draws)[0]
    se = np.sqrt(exact_var / reps.size)
    assert abs(reps.mean() - exact_mean) < 4 * se
    assert reps.var() == pytest.approx(exact_var, rel=0.05)


def test_fixed_run_bootstrap_matches_exact_enumeration():
    x = np.array([1.0, 4.0, -2.0, 0.5])
    values, probs = zip(*[(w @ x / 4.0, p) for w, p in _compositions(4)], strict=True)
    values, probs = np.array(values), np.array(probs)
    exact_mean = probs @ values
    exact_var = probs @ (values - exact_mean) ** 2
    counts = draw_counts(np.random.default_rng(3), 4, 40_000)
    reps = fixed_run_ratio(x[None], np.ones((1, 4)), counts)[0]
    assert abs(reps.mean() - exact_mean) < 4 * np.sqrt(exact_var / reps.size)
    assert reps.var() == pytest.approx(exact_var, rel=0.05)


def test_crossed_statistic_equals_direct_mean_over_resampled_cells():
    rng = np.random.default_rng(11)
    x = rng.normal(size=(3, 5))
    draws = draw_crossed(rng, 3, 5, 200)
    vectorized = crossed_ratio(x[None], np.ones((1, 3, 5)), draws, dtype=np.float64)[0]
    for b in range(draws.n_replicates):  # the plain loop, with the same draws expanded to indices
        seeds = np.repeat(np.arange(3), draws.seed_counts[b].astype(int))
        scens = np.repeat(np.arange(5), draws.scenario_counts[b].astype(int))
        direct = x[np.ix_(seeds, scens)].mean()
        assert vectorized[b] == pytest.approx(direct, abs=1e-12)


def test_pooled_ratio_equals_loop_over_sizes():
    rng = np.random.default_rng(5)
    parts = []
    for n_seed in (2, 3):
        numer = rng.integers(0, 3, size=(1, n_seed, 4)).astype(float)
        denom = numer + rng.integers(1, 3, size=(1, n_seed, 4))
        parts.append((numer, denom, draw_crossed(rng, n_seed, 4, 50)))
    pooled = pooled_crossed_ratio(parts, dtype=np.float64)[0]
    for b in range(50):
        top = sum(d.seed_counts[b] @ n[0] @ d.scenario_counts[b] for n, _, d in parts)
        bottom = sum(d.seed_counts[b] @ dn[0] @ d.scenario_counts[b] for _, dn, d in parts)
        assert pooled[b] == pytest.approx(top / bottom, abs=1e-12)


@pytest.mark.parametrize("chunk", [1, 7, 64, 10_000])
def test_chunk_size_does_not_change_replicates(chunk):
    rng = np.random.default_rng(2)
    x = rng.normal(size=(4, 3, 9))
    draws = draw_crossed(rng, 3, 9, 300)
    reference = crossed_ratio(x, np.ones_like(x), draws, chunk=300, dtype=np.float64)
    chunked = crossed_ratio(x, np.ones_like(x), draws, chunk=chunk, dtype=np.float64)
    np.testing.assert_allclose(chunked, reference, rtol=0, atol=1e-12)


def test_float32_products_agree_with_float64_within_tolerance():
    rng = np.random.default_rng(8)
    x = rng.exponential(3.0, size=(5, 6, 1400)) * rng.binomial(1, 0.15, size=(5, 6, 1400))
    draws = draw_crossed(rng, 6, 1400, 500)
    single = crossed_ratio(x, np.ones_like(x), draws)  # the default float32 products
    double = crossed_ratio(x, np.ones_like(x), draws, dtype=np.float64)
    np.testing.assert_allclose(single, double, rtol=1e-5, atol=1e-7)


def test_weighted_sums_dedupes_identical_rows_without_changing_results():
    rng = np.random.default_rng(4)
    row = rng.normal(size=6)
    values = np.stack([row, rng.normal(size=6), row])
    counts = draw_counts(rng, 6, 20)
    out = weighted_sums(values, counts, dtype=np.float64)
    np.testing.assert_allclose(out, values @ counts.T.astype(float), atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.integers(0, 5), min_size=1, max_size=30), st.integers(0, 2**32 - 1))
def test_stratified_counts_preserve_every_stratum_in_every_replicate(strata, seed):
    strata = np.array(strata)
    counts = draw_stratified_counts(np.random.default_rng(seed), strata, 64).astype(int)
    for code in np.unique(strata):
        assert (counts[:, strata == code].sum(axis=1) == (strata == code).sum()).all()


def test_draw_crossed_rejects_mismatched_strata():
    with pytest.raises(ValueError, match="strata"):
        draw_crossed(np.random.default_rng(0), 2, 3, 5, strata=np.array([0, 1]))


def test_crossed_sums_reject_shape_mismatch():
    draws = CrossedDraws(np.ones((2, 3), np.float32), np.ones((2, 4), np.float32))
    with pytest.raises(ValueError, match="do not match"):
        crossed_ratio(np.ones((1, 2, 4)), np.ones((1, 2, 4)), draws)
