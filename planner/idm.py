"""The Intelligent Driver Model's acceleration (Treiber, Hennecke and Helbing 2000), elementwise.

a = a_max [1 - (v / v0)^delta - (s* / s)^2],  s* = s0 + max(0, v T + v (v - v_lead) / (2 sqrt(a_max b))).

The gap s is floored at s0 (as nuPlan's IDM agents do) so a box already closer than s0 to its leader
gets a finite, strong braking demand instead of a division by zero.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from records.arrays import NDArrayFloat


def idm_acceleration_mps2(
    speed_mps: npt.ArrayLike,
    desired_speed_mps: npt.ArrayLike,
    gap_m: npt.ArrayLike,
    lead_speed_mps: npt.ArrayLike,
    *,
    min_gap_m: float,
    time_headway_s: float,
    max_accel_mps2: float,
    comfortable_decel_mps2: float,
    exponent: float,
) -> NDArrayFloat:
    """IDM acceleration for arrays broadcast together; an infinite gap gives the free-road term only."""
    v = np.asarray(speed_mps, dtype=np.float64)
    v0 = np.asarray(desired_speed_mps, dtype=np.float64)
    gap = np.maximum(np.asarray(gap_m, dtype=np.float64), min_gap_m)
    dv = v - np.asarray(lead_speed_mps, dtype=np.float64)
    s_star = min_gap_m + np.maximum(
        0.0, v * time_headway_s + v * dv / (2.0 * np.sqrt(max_accel_mps2 * comfortable_decel_mps2))
    )
    accel: NDArrayFloat = max_accel_mps2 * (1.0 - (v / v0) ** exponent - (s_star / gap) ** 2)
    return accel
