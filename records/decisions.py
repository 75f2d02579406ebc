"""What the planner hands to the evaluation driver: plain arrays per scenario (and per run).

Shapes: C candidates of the scenario (all routes together), R routes, M = 6 modes, S footprint
scales, H outcome horizons, T settings, arms indexed by `records.choices.ARMS` (0 = joint,
1 = control). Candidates and recorded outcomes depend only on the scenario; scores and decisions
on the run too.
"""

from __future__ import annotations

from dataclasses import dataclass

from records.arrays import NDArrayBool, NDArrayFloat, NDArrayInt
from records.choices import ClearanceReading, ReactiveRule


@dataclass(frozen=True)
class CandidateSet:
    """Kinematically feasible, map-contained candidate trajectories of one scenario."""

    candidate_ids: tuple[str, ...]  # (C,) stable, e.g. "<route_id>/a+2/l-0.75"
    route_index: NDArrayInt  # (C,) index into Scenario.routes
    accel_target_mps2: NDArrayFloat  # (C,)
    lateral_offset_m: NDArrayFloat  # (C,)
    xy_m: NDArrayFloat  # (C, 60, 2)
    heading_rad: NDArrayFloat  # (C, 60)
    progress_m: NDArrayFloat  # (C,) route progress at 6 s
    progress_cost: NDArrayFloat  # (C,) unweighted -s/50
    comfort_cost: NDArrayFloat  # (C,) unweighted mean (a/4)^2 + mean (j/6)^2 + mean (a_lat/4)^2


@dataclass(frozen=True)
class RecordedOutcomes:
    """Each candidate against the recorded futures, at available actor/time pairs only."""

    footprint_scales: NDArrayFloat  # (S,)
    horizons_s: NDArrayFloat  # (H,)
    overlap: NDArrayBool  # (S, H, C) footprint overlaps a recorded actor within the horizon
    clearance_cost: NDArrayFloat  # (S, H, C) unweighted clearance term
    cost: NDArrayFloat  # (S, H, C) 100 overlap + 10 clearance + progress + comfort (full plan)
    regret: NDArrayFloat  # (S, H, C) cost minus the lowest cost on the candidate's route
    clearance_reading: ClearanceReading  # over which steps the clearance term averages


@dataclass(frozen=True)
class ReactiveOutcomes:
    """Each candidate against its own reactive traffic (`records.reactive.ReactiveTraffic`).

    The terms of `RecordedOutcomes` under traffic rolled out to answer that candidate: only boxes
    that exist at a step (`ReactiveTraffic.valid`) can overlap or count for clearance.
    """

    rule: ReactiveRule  # which rules drove the traffic
    footprint_scales: NDArrayFloat  # (S,)
    horizons_s: NDArrayFloat  # (H,)
    overlap: NDArrayBool  # (S, H, C) footprint overlaps the candidate's reactive traffic within the horizon
    clearance_cost: NDArrayFloat  # (S, H, C) unweighted clearance term
    cost: NDArrayFloat  # (S, H, C) weighted overlap + clearance + progress + comfort (full plan)
    regret: NDArrayFloat  # (S, H, C) reactive cost minus the lowest reactive cost on the route
    clearance_reading: ClearanceReading  # over which steps the clearance term averages


@dataclass(frozen=True)
class RunScores:
    """Forecast-dependent, setting-independent ingredients of one scenario-run."""

    footprint_scales: NDArrayFloat  # (S,)
    av_mode_distance_m: NDArrayFloat  # (C, M) mean distance over 6 s between candidate and AV mode
    supported: NDArrayBool  # (C,) some AV mode within the run's support threshold
    route_fallback: NDArrayBool  # (R,) some candidate of the route unsupported
    traffic_collision: NDArrayFloat  # (S, C, M) 1 where the candidate overlaps traffic scene m
    traffic_clearance_cost: NDArrayFloat  # (S, C, M) unweighted clearance term against scene m
    fallback_collision: NDArrayFloat  # (S, C) marginal-fallback expectation of the any-collision term
    fallback_clearance_cost: NDArrayFloat  # (S, C) its expectation of the clearance term


@dataclass(frozen=True)
class SettingDecisions:
    """Both arms' weights, costs and selections at every setting of one scenario-run."""

    setting_ids: tuple[str, ...]  # (T,)
    weights: NDArrayFloat  # (T, 2, C, M) conditioned traffic-scene weights w_m(c)
    candidate_cost: NDArrayFloat  # (T, 2, C) expected cost from the forecast (pre-fallback)
    offline_cost: NDArrayFloat  # (T, 2, C) after fallback: fallback routes use the marginal cost
    preselected: NDArrayInt  # (T, 2, R) candidate index chosen before fallback
    selected: NDArrayInt  # (T, 2, R) candidate index chosen offline (after fallback)
    cost_changed: NDArrayBool  # (T, R) range of control-minus-joint cost differences > 1e-12
    rank_changed: NDArrayBool  # (T, R) complete (cost, id) order differs
