"""Unweighted cost terms and the weighted total."""

import numpy as np

from planner.config import PlannerConfig
from planner.costs import (
    clearance_term,
    closest_separation_m,
    collision_term,
    comfort_term,
    progress_term,
    total_cost,
)


def test_traffic_terms_from_separations():
    sep = np.array([[[5.0, 2.0, -0.1], [1.0, 8.0, 9.0]]])  # (1, A=2, T=3)
    closest = closest_separation_m(sep)
    np.testing.assert_allclose(closest, [[1.0, 2.0, -0.1]])
    assert collision_term(closest)[0] == 1.0
    np.testing.assert_allclose(clearance_term(closest, 4.0), [np.mean([(3 / 4) ** 2, (2 / 4) ** 2, 1.0])])


def test_invalid_pairs_are_ignored_and_empty_times_cost_nothing():
    sep = np.array([[-1.0, 3.0], [2.0, 9.0]])  # (A=2, T=2)
    valid = np.array([[False, True], [True, False]])
    closest = closest_separation_m(sep, valid)
    np.testing.assert_allclose(closest, [2.0, 3.0])
    assert collision_term(closest) == 0.0
    np.testing.assert_allclose(clearance_term(closest_separation_m(sep, np.zeros((2, 2), bool)), 4.0), 0.0)


def test_weighted_total_and_plan_terms():
    c = PlannerConfig()
    np.testing.assert_allclose(progress_term(50.0), -1.0)
    np.testing.assert_allclose(
        comfort_term(np.full(3, 4.0), np.full(2, 6.0), np.full(3, 2.0), c), 1 + 1 + 0.25
    )
    np.testing.assert_allclose(total_cost(1.0, 0.5, -1.0, 0.2, c), 100 + 5 - 1 + 0.2)
