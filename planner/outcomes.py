"""Recorded-trajectory outcomes: each candidate against the recorded futures (after selection only).

Only actor/time pairs with a recorded state count; recorded traffic cannot react to the candidate,
so these are diagnostics. Outcome horizons truncate the collision and clearance terms only;
progress and comfort are always the full 6 s plan. Regret is the cost minus the lowest cost on the
candidate's route, at the same footprint scale, horizon and clearance reading.

The clearance term is a time mean, and many recorded tracks end early, so it depends on which steps
count (`records.choices.ClearanceReading`): "all_steps" (the package's reading) averages over every
step of the horizon, a step without any recorded actor adding no penalty; "observed_steps" averages
over the steps with at least one recorded actor only (0 when there is none), so a candidate is not
credited with clearance where nothing was recorded. The overlap indicator is the same under both.
`PlannerConfig.clearance_reading` names the reading the analysis reports; ingest stores both.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from planner.config import PlannerConfig
from planner.costs import clearance_penalty, closest_separation_m, collision_term, total_cost
from planner.footprints import candidate_tracks, recorded_traffic_tracks
from planner.geometry import sat_separation_near_m
from planner.settings import FOOTPRINT_SCALES, OUTCOME_HORIZONS_S
from records.arrays import NDArrayBool, NDArrayFloat, NDArrayInt
from records.choices import CLEARANCE_READINGS, ClearanceReading
from records.decisions import CandidateSet, RecordedOutcomes
from records.scenario import SAMPLE_HZ, Scenario


def route_regret(cost: NDArrayFloat, route_index: NDArrayInt) -> NDArrayFloat:
    """Regret: cost (..., C) minus the minimum cost over candidates on the same route (..., C); C may be 0."""
    best = np.full(cost.shape[:-1] + (int(route_index.max(initial=-1)) + 1,), np.inf)
    for r in np.unique(route_index):
        best[..., r] = cost[..., route_index == r].min(axis=-1)
    regret: NDArrayFloat = cost - best[..., route_index]
    return regret


def recorded_clearance_term(
    closest_m: NDArrayFloat, observed: NDArrayBool, margin_m: float, reading: ClearanceReading
) -> NDArrayFloat:
    """Clearance term (...) from the per-step closest recorded separation (..., T).

    Args:
        closest_m: closest separation to any recorded actor per step (+inf where none is recorded).
        observed: (T,) whether some recorded actor has a state at the step, or (C, T) per candidate
            (the last axis of `closest_m`'s leading ones is C): reactive traffic differs by candidate.
        margin_m: clearance margin of the penalty [max(0, (margin - r) / margin)]^2.
        reading: "all_steps" (mean over all T steps) or "observed_steps" (mean over observed ones).
    """
    penalty = clearance_penalty(closest_m, margin_m)  # 0 where closest is +inf
    if reading == "all_steps":
        term: NDArrayFloat = penalty.mean(axis=-1)
        return term
    if reading == "observed_steps":
        if observed.ndim == 2 and observed.shape[0] and (observed == observed[:1]).all():
            observed = observed[0]  # one pattern shared by every candidate (the usual case)
        if observed.ndim == 2:  # per candidate: each distinct step pattern as a (T,) mask
            out = np.zeros(penalty.shape[:-1])
            patterns, group = np.unique(observed, axis=0, return_inverse=True)
            for k, pattern in enumerate(patterns):
                rows = np.flatnonzero(group.reshape(-1) == k)
                out[..., rows] = recorded_clearance_term(closest_m[..., rows, :], pattern, margin_m, reading)
            return out
        n_observed = int(np.count_nonzero(observed))
        if n_observed == 0:
            return np.zeros(penalty.shape[:-1])
        observed_term: NDArrayFloat = penalty[..., observed].sum(axis=-1) / n_observed
        return observed_term
    raise ValueError(f"clearance reading must be one of {CLEARANCE_READINGS}, got {reading!r}")


def outcome_steps(horizons_s: NDArrayFloat, config: PlannerConfig) -> NDArrayInt:
    """(H,) steps of each outcome horizon; raises unless every horizon lies in (0, config.horizon_s]."""
    steps: NDArrayInt = np.rint(horizons_s * SAMPLE_HZ).astype(np.int64)
    if np.any(steps < 1) or np.any(steps > config.n_steps):
        raise ValueError(f"outcome horizons must lie in (0, {config.horizon_s}] s, got {tuple(horizons_s)}")
    return steps


class OutcomeTerms(NamedTuple):
    """The outcome arrays (S, H, C) of one clearance reading."""

    overlap: NDArrayBool
    clearance_cost: NDArrayFloat
    cost: NDArrayFloat
    regret: NDArrayFloat


def outcome_fields_by_reading(
    closest_m: NDArrayFloat,
    observed: NDArrayBool,
    candidates: CandidateSet,
    config: PlannerConfig,
    scales: NDArrayFloat,
    horizons_s: NDArrayFloat,
    readings: Sequence[ClearanceReading],
) -> list[dict[str, Any]]:
    """The fields of an outcome record (`RecordedOutcomes`, `ReactiveOutcomes`) per clearance reading.

    Overlap, clearance, cost and regret (S, H, C) from the closest separations (S, C, T) at
    footprint `scales`; `observed` is (T,) or (C, T) (`recorded_clearance_term`). Shared by the
    recorded and the reactive outcomes, which differ only in the traffic the separations were
    measured against.
    """
    terms = _outcome_terms_by_reading(
        closest_m, observed, candidates, config, outcome_steps(horizons_s, config), readings
    )
    return [
        {"footprint_scales": scales, "horizons_s": horizons_s, "clearance_reading": reading, **t._asdict()}
        for reading, t in zip(readings, terms, strict=True)
    ]


def _outcome_terms_by_reading(
    closest_m: NDArrayFloat,
    observed: NDArrayBool,
    candidates: CandidateSet,
    config: PlannerConfig,
    steps: NDArrayInt,
    readings: Sequence[ClearanceReading],
) -> list[OutcomeTerms]:
    overlap = np.stack([collision_term(closest_m[..., :n]) for n in steps], axis=1) > 0  # (S, H, C)
    out = []
    for reading in readings:
        clearance = np.stack(
            [
                recorded_clearance_term(
                    closest_m[..., :n], observed[..., :n], config.clearance_margin_m, reading
                )
                for n in steps
            ],
            axis=1,
        )
        cost = total_cost(
            overlap.astype(np.float64), clearance, candidates.progress_cost, candidates.comfort_cost, config
        )
        out.append(OutcomeTerms(overlap, clearance, cost, route_regret(cost, candidates.route_index)))
    return out


def score_recorded_outcomes_by_reading(
    scenario: Scenario,
    candidates: CandidateSet,
    config: PlannerConfig,
    footprint_scales: Sequence[float] = FOOTPRINT_SCALES,
    horizons_s: Sequence[float] = OUTCOME_HORIZONS_S,
    readings: Sequence[ClearanceReading] = CLEARANCE_READINGS,
) -> tuple[RecordedOutcomes, ...]:
    """`score_recorded_outcomes` under each clearance reading, the separations computed once."""
    scales = np.asarray(footprint_scales, dtype=np.float64)
    n_cand = len(candidates.candidate_ids)
    valid = scenario.future_valid[1:, : config.n_steps]
    observed: NDArrayBool = np.asarray(valid.any(axis=0), dtype=bool).reshape(config.n_steps)
    if scenario.n_traffic and n_cand:
        sep = sat_separation_near_m(
            candidate_tracks(candidates, config),
            recorded_traffic_tracks(scenario, config),
            scales,
            config.clearance_margin_m,
        )
        closest = closest_separation_m(sep, valid)  # (S, C, T)
    else:
        closest = np.full((len(scales), n_cand, config.n_steps), np.inf)
    horizons = np.asarray(horizons_s, dtype=np.float64)
    fields = outcome_fields_by_reading(closest, observed, candidates, config, scales, horizons, readings)
    return tuple(RecordedOutcomes(**f) for f in fields)


def score_recorded_outcomes(
    scenario: Scenario,
    candidates: CandidateSet,
    config: PlannerConfig,
    footprint_scales: Sequence[float] = FOOTPRINT_SCALES,
    horizons_s: Sequence[float] = OUTCOME_HORIZONS_S,
    clearance_reading: ClearanceReading | None = None,
) -> RecordedOutcomes:
    """Overlap, clearance term, cost and regret (S, H, C) of every candidate against recorded traffic.

    `clearance_reading` defaults to the config's (`PlannerConfig.clearance_reading`).
    """
    reading = config.clearance_reading if clearance_reading is None else clearance_reading
    (outcomes,) = score_recorded_outcomes_by_reading(
        scenario, candidates, config, footprint_scales, horizons_s, (reading,)
    )
    return outcomes
