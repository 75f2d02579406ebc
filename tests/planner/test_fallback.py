"""The marginal fallback's expectations equal brute-force enumeration of joint actor modes."""

import itertools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.costs import clearance_penalty
from planner.fallback import expected_clearance_term, expected_collision, fallback_terms

MARGIN_M = 4.0


def brute_force(clearance, overlap_ever, probs):
    """Enumerate every joint mode assignment (one persistent mode per actor)."""
    n_actors, n_modes, _ = clearance.shape
    e_collision, e_clearance = 0.0, 0.0
    for modes in itertools.product(range(n_modes), repeat=n_actors):
        weight = np.prod([probs[a, m] for a, m in enumerate(modes)])
        r_min = np.min([clearance[a, m] for a, m in enumerate(modes)], axis=0)  # (T,)
        e_clearance += weight * clearance_penalty(r_min, MARGIN_M).mean()
        e_collision += weight * float(any(overlap_ever[a, m] for a, m in enumerate(modes)))
    return e_collision, e_clearance


@st.composite
def small_cases(draw):
    n_actors = draw(st.integers(1, 3))
    n_modes = draw(st.integers(1, 4))
    steps = draw(st.integers(1, 4))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    # A coarse grid of values makes ties (between and within actors) common.
    clearance = rng.choice([0.0, 0.5, 1.0, 2.5, 3.9, 4.0, 6.0, np.inf], size=(n_actors, n_modes, steps))
    probs = rng.dirichlet(np.ones(n_modes), size=n_actors)
    if draw(st.booleans()):
        probs[0, 0] = 0.0
        probs[0] /= probs[0].sum() if probs[0].sum() > 0 else 1.0
        if probs[0].sum() == 0:
            probs[0, -1] = 1.0
    overlap = rng.random((n_actors, n_modes)) < 0.3
    return clearance, overlap, probs


@given(small_cases())
@settings(max_examples=80, deadline=None)
def test_fallback_expectations_equal_brute_force(case):
    clearance, overlap, probs = case
    e_col, e_clear = brute_force(clearance, overlap, probs)
    np.testing.assert_allclose(expected_collision(overlap, probs), e_col, atol=1e-12)
    np.testing.assert_allclose(expected_clearance_term(clearance, probs, MARGIN_M), e_clear, atol=1e-12)


def test_fallback_vectorizes_over_leading_axes():
    rng = np.random.default_rng(1)
    clearance = rng.uniform(0, 6, size=(2, 3, 3, 2, 5))
    probs = rng.dirichlet(np.ones(2), size=3)
    batch = expected_clearance_term(clearance, probs, MARGIN_M)
    assert batch.shape == (2, 3)
    for i, j in itertools.product(range(2), range(3)):
        np.testing.assert_allclose(
            batch[i, j], brute_force(clearance[i, j], np.zeros((3, 2), bool), probs)[1]
        )


def test_expectation_is_not_a_product_of_per_actor_expectations():
    # Two actors, each near (1 m) with probability 1/2: the closest-actor penalty is not the mean of
    # per-actor penalties.
    clearance = np.array([[[1.0], [np.inf]], [[1.0], [np.inf]]])
    probs = np.full((2, 2), 0.5)
    expected = 0.75 * clearance_penalty(1.0, MARGIN_M)
    np.testing.assert_allclose(expected_clearance_term(clearance, probs, MARGIN_M), expected)


@given(small_cases(), st.floats(-1.0, 0.0))
@settings(max_examples=60, deadline=None)
def test_one_pass_terms_from_signed_separations_equal_both_expectations(case, overlap_depth_m):
    clearance, overlap, probs = case
    # Signed separations: overlapping modes get a non-positive value at one step.
    signed = clearance.copy()
    signed[..., 0] = np.where(overlap, overlap_depth_m, signed[..., 0])
    collision, clear = fallback_terms(signed, probs, MARGIN_M)
    ever = signed.min(axis=-1) <= 0
    np.testing.assert_array_equal(collision, expected_collision(ever, probs))
    np.testing.assert_array_equal(clear, expected_clearance_term(np.maximum(signed, 0), probs, MARGIN_M))
    np.testing.assert_array_equal(clear, expected_clearance_term(signed, probs, MARGIN_M))
    e_col, e_clear = brute_force(np.maximum(signed, 0), ever, probs)
    np.testing.assert_allclose([collision, clear], [e_col, e_clear], atol=1e-12)


def test_one_pass_terms_keep_leading_axes():
    rng = np.random.default_rng(3)
    signed = rng.uniform(-1, 6, size=(2, 3, 3, 2, 5))
    probs = rng.dirichlet(np.ones(2), size=3)
    collision, clear = fallback_terms(signed, probs, MARGIN_M)
    assert collision.shape == clear.shape == (2, 3)
    np.testing.assert_array_equal(collision, expected_collision(signed.min(axis=-1) <= 0, probs))
    np.testing.assert_array_equal(clear, expected_clearance_term(np.maximum(signed, 0), probs, MARGIN_M))


def test_float32_values_compare_against_the_margin_as_float64():
    # float32(4.1) lies just below 4.1: inside the margin (a tiny penalty), as its float64 value is.
    clearance = np.full((1, 2, 3), 4.1, dtype=np.float32)
    probs = np.array([[0.5, 0.5]])
    for margin_m in (4.1, 4.0, 5.0):
        np.testing.assert_array_equal(
            expected_clearance_term(clearance, probs, margin_m),
            expected_clearance_term(clearance.astype(np.float64), probs, margin_m),
        )
    assert expected_clearance_term(clearance, probs, 4.1) > 0
