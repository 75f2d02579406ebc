"""Reactive outcomes: each candidate against traffic that answers it (after selection only, issue 15).

The recorded outcomes (`planner.outcomes`) score every candidate against the one recorded future,
which reacted to what the AV really did. Here candidate c is scored against its own rollout
(`records.reactive.ReactiveTraffic`, rows c): the same terms, horizons, footprint scales and
weights (`planner.outcomes.outcome_fields_by_reading`), so the two kinds differ only in the traffic.
Regret is the reactive cost minus the lowest reactive cost on the candidate's route.

Which boxes count: an actor's box exists at a step where `ReactiveTraffic.valid` says so (a
replayed log actor exists where it was recorded, a simulated one where the rule keeps it), and only
boxes that both exist at that step can overlap; the AV's candidate box always exists.

Clearance readings apply per candidate: 'all_steps' averages the penalty over every step of the
horizon (a step without any existing box adds none), 'observed_steps' over the steps at which some
box of that candidate's traffic exists. Traffic that equals the recorded future (valid = the
recorded validity) therefore gives exactly the recorded outcomes under both readings.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import fields

import numpy as np

from planner.config import PlannerConfig
from planner.costs import closest_separation_m
from planner.footprints import candidate_tracks, traffic_tracks
from planner.geometry import BoxTracks, sat_separation_near_m
from planner.outcomes import outcome_fields_by_reading
from planner.settings import FOOTPRINT_SCALES, OUTCOME_HORIZONS_S
from records.arrays import NDArrayBool, NDArrayFloat
from records.choices import CLEARANCE_READINGS, ClearanceReading
from records.decisions import CandidateSet, ReactiveOutcomes
from records.reactive import ReactiveTraffic
from records.scenario import Scenario

_GROUP_ELEMENTS = 2_000_000


def _rows(tracks: BoxTracks, start: int, stop: int) -> BoxTracks:
    return BoxTracks(*(getattr(tracks, f.name)[start:stop] for f in fields(BoxTracks)))


def reactive_closest_separation_m(
    scenario: Scenario,
    candidates: CandidateSet,
    traffic: ReactiveTraffic,
    config: PlannerConfig,
    footprint_scales: NDArrayFloat,
) -> tuple[NDArrayFloat, NDArrayBool]:
    """Closest separation (S, C, T) of each candidate to its own traffic, and (C, T) box existence.

    +inf where no box of that candidate's traffic exists (or all are beyond the clearance margin).
    """
    n_cand, n_steps = len(candidates.candidate_ids), config.n_steps
    n_actors = scenario.n_traffic
    if traffic.valid.shape[:2] != (n_cand, n_actors) or traffic.valid.shape[2] < n_steps:
        raise ValueError(
            f"scenario {scenario.scenario_id}: reactive traffic {traffic.valid.shape} does not match "
            f"{n_cand} candidates x {n_actors} traffic actors x {n_steps} steps"
        )
    valid = np.asarray(traffic.valid[:, :, :n_steps], dtype=bool)  # (C, A, T)
    observed: NDArrayBool = np.asarray(valid.any(axis=1), dtype=bool)  # (C, T)
    closest = np.full((len(footprint_scales), n_cand, n_steps), np.inf)
    if not (n_actors and n_cand):
        return closest, observed
    av = candidate_tracks(candidates, config)
    boxes = traffic_tracks(
        scenario, traffic.xy_m[:, :, :n_steps], traffic.heading_rad[:, :, :n_steps], valid, config
    )  # C * A tracks, candidate-major
    # One call per group of G candidates against the group's traffic, asking only for the pairs of
    # a candidate and its own traffic (each pair's separation is computed on its own, so the values
    # equal per-candidate calls): the diagonal block. G bounds the (S, G, G A, T) result at about
    # _GROUP_ELEMENTS values.
    n_scales = len(footprint_scales)
    group = max(1, int(np.sqrt(_GROUP_ELEMENTS / (n_scales * n_actors * n_steps))))
    for lo in range(0, n_cand, group):
        hi = min(lo + group, n_cand)
        own_traffic = np.kron(np.eye(hi - lo, dtype=bool), np.ones((1, n_actors), dtype=bool))  # (G, G A)
        sep = sat_separation_near_m(
            _rows(av, lo, hi),
            _rows(boxes, lo * n_actors, hi * n_actors),
            footprint_scales,
            config.clearance_margin_m,
            pairs=own_traffic,
        )  # (S, G, G A, T), +inf off candidate c's own traffic
        diag = np.arange(hi - lo)
        own = sep.reshape(n_scales, hi - lo, hi - lo, n_actors, n_steps)[:, diag, diag]  # (S, G, A, T)
        closest[:, lo:hi] = closest_separation_m(own, valid[lo:hi])
    return closest, observed


def score_reactive_outcomes_by_reading(
    scenario: Scenario,
    candidates: CandidateSet,
    traffic: ReactiveTraffic,
    config: PlannerConfig,
    footprint_scales: Sequence[float] = FOOTPRINT_SCALES,
    horizons_s: Sequence[float] = OUTCOME_HORIZONS_S,
    readings: Sequence[ClearanceReading] = CLEARANCE_READINGS,
) -> tuple[ReactiveOutcomes, ...]:
    """Overlap, clearance, cost and regret (S, H, C) against each candidate's own traffic, per reading."""
    scales = np.asarray(footprint_scales, dtype=np.float64)
    horizons = np.asarray(horizons_s, dtype=np.float64)
    closest, observed = reactive_closest_separation_m(scenario, candidates, traffic, config, scales)
    fields = outcome_fields_by_reading(closest, observed, candidates, config, scales, horizons, readings)
    return tuple(ReactiveOutcomes(rule=traffic.rule, **f) for f in fields)
