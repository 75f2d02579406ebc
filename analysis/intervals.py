"""Interval rules: bootstrap percentile intervals and descriptive seed-t intervals.

Percentile intervals use linear interpolation between order statistics (numpy's 'linear' method,
the same rule as scipy.stats.bootstrap(method='percentile')); scipy's default is BCa, which we do
not use. Seed-t intervals use Student's t with n - 1 degrees of freedom over the run effects; with
six seeds that share one scenario set they are reported descriptively, not as formal tests.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

from ingest.typing import NDArrayFloat

DEFAULT_CONFIDENCE = 0.95


@dataclass(frozen=True)
class Bounds:
    """Estimates with lower and upper interval ends, all of one shape."""

    estimate: NDArrayFloat
    lo: NDArrayFloat
    hi: NDArrayFloat


def _check_confidence(confidence: float) -> None:
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence}")


def percentile_bounds(
    estimate: NDArrayFloat, replicates: NDArrayFloat, confidence: float = DEFAULT_CONFIDENCE
) -> Bounds:
    """Percentile interval of bootstrap replicates along the last axis, linear interpolation.

    Args:
        estimate: (K,) point estimates on the original data.
        replicates: (K, B); NaN replicates (an empty denominator) are dropped.
    """
    _check_confidence(confidence)
    replicates = np.asarray(replicates, dtype=np.float64)
    alpha = (1.0 - confidence) / 2.0
    if np.isnan(replicates).any():  # nanquantile loops over rows; use it only when needed
        with np.errstate(invalid="ignore"):
            lo, hi = np.nanquantile(replicates, [alpha, 1.0 - alpha], axis=-1, method="linear")
    else:
        lo, hi = np.quantile(replicates, [alpha, 1.0 - alpha], axis=-1, method="linear")
    return Bounds(np.asarray(estimate, dtype=np.float64), lo, hi)


def seed_t_bounds(run_effects: NDArrayFloat, confidence: float = DEFAULT_CONFIDENCE) -> Bounds:
    """Mean of run effects with a t interval, n - 1 degrees of freedom, along the last axis.

    Args:
        run_effects: (..., n) one effect per trained run (n >= 2).
    """
    _check_confidence(confidence)
    run_effects = np.asarray(run_effects, dtype=np.float64)
    n = run_effects.shape[-1]
    if n < 2:
        raise ValueError(f"a seed-t interval needs at least two runs, got {n}")
    mean = run_effects.mean(axis=-1)
    sem = run_effects.std(axis=-1, ddof=1) / np.sqrt(n)
    half = stats.t.ppf(0.5 + confidence / 2.0, df=n - 1) * sem
    return Bounds(mean, mean - half, mean + half)
