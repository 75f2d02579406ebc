"""Support calibration rule: the smallest threshold covering >= 90% of development scenarios."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.support import calibrate_support_threshold, scenario_support_statistic, supported


@given(st.lists(st.floats(0.0, 50.0), min_size=1, max_size=60), st.sampled_from([0.5, 0.9, 1.0]))
@settings(max_examples=80, deadline=None)
def test_threshold_is_the_smallest_value_reaching_coverage(stats, coverage):
    x = np.array(stats)
    t = calibrate_support_threshold(x, coverage)
    assert np.mean(x <= t) >= coverage - 1e-12
    smaller = x[x < t]
    if smaller.size:
        assert np.mean(x <= smaller.max()) < coverage


def test_scenario_statistic_and_support():
    assert scenario_support_statistic([1.0, 7.5, 3.0]) == 7.5
    assert scenario_support_statistic([]) == 0.0
    np.testing.assert_array_equal(supported([1.0, 9.0], 8.47), [True, False])
    assert calibrate_support_threshold(np.arange(10.0), 0.9) == 8.0
    with pytest.raises(ValueError, match="non-empty"):
        calibrate_support_threshold([])
