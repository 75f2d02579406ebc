"""Oriented footprint tracks of candidates, forecasts and recorded traffic, ready for the SAT test.

AV2 tracks carry no object dimensions, so footprints come from the actor type (PlannerConfig).
Predicted paths get headings from their displacement, starting at the observed state at t = 49.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from planner.config import PlannerConfig
from planner.geometry import BoxTracks, box_tracks, path_headings_rad
from records.decisions import CandidateSet
from records.scenario import CURRENT_STEP, Scenario


def candidate_tracks(candidates: CandidateSet, config: PlannerConfig) -> BoxTracks:
    """(C, T) AV footprint tracks of the candidates."""
    length_m, width_m = config.av_footprint_m
    return box_tracks(candidates.xy_m, candidates.heading_rad, length_m, width_m)


def predicted_traffic_tracks(
    scenario: Scenario, traffic_xy_m: npt.ArrayLike, actor_axis: int, config: PlannerConfig
) -> BoxTracks:
    """Footprint tracks of predicted traffic (..., T, 2) flattened in C order over the leading axes.

    `actor_axis` names the leading axis that indexes traffic actors (0 for (A, M, T, 2), 1 for
    (M, A, T, 2)); headings come from displacement, seeded with each actor's observed state.
    """
    xy = np.asarray(traffic_xy_m, dtype=np.float64)
    n_actors = scenario.n_traffic
    if xy.ndim != 4 or xy.shape[actor_axis] != n_actors:
        raise ValueError(
            f"forecast has shape {xy.shape}; expected {n_actors} traffic actors on axis {actor_axis}"
        )
    shape = [1, 1]
    shape[actor_axis] = n_actors
    start_xy = scenario.history_xy_m[1:, CURRENT_STEP].reshape(*shape, 2)
    start_heading = scenario.history_heading_rad[1:, CURRENT_STEP].reshape(shape)
    heading = path_headings_rad(xy, start_xy, start_heading)
    length_m, width_m = config.actor_dims_m(scenario.actor_type[1:])
    length_m = np.broadcast_to(length_m.reshape(shape), xy.shape[:2])
    width_m = np.broadcast_to(width_m.reshape(shape), xy.shape[:2])
    n_steps = xy.shape[2]
    return box_tracks(
        xy.reshape(-1, n_steps, 2), heading.reshape(-1, n_steps), length_m.reshape(-1), width_m.reshape(-1)
    )


def recorded_traffic_tracks(scenario: Scenario, config: PlannerConfig) -> BoxTracks:
    """(A, T) footprint tracks of the recorded futures (zeros where no state is recorded)."""
    return traffic_tracks(
        scenario, scenario.future_xy_m[1:], scenario.future_heading_rad[1:], scenario.future_valid[1:], config
    )


def traffic_tracks(
    scenario: Scenario,
    xy_m: npt.ArrayLike,
    heading_rad: npt.ArrayLike,
    valid: npt.ArrayLike,
    config: PlannerConfig,
) -> BoxTracks:
    """Footprint tracks of traffic futures (..., A, T, 2), actors in Scenario.track_ids[1:] order, flattened.

    Zeros where `valid` is False (no box then); the recorded futures and each candidate's reactive
    traffic (`records.reactive.ReactiveTraffic`) are packed alike.
    """
    mask = np.asarray(valid, dtype=bool)
    xy = np.where(mask[..., None], np.asarray(xy_m, dtype=np.float64), 0.0)
    heading = np.where(mask, np.asarray(heading_rad, dtype=np.float64), 0.0)
    length_m, width_m = config.actor_dims_m(scenario.actor_type[1:])
    lead = xy.shape[:-2]  # (..., A)
    n_steps = xy.shape[-2]
    return box_tracks(
        xy.reshape(-1, n_steps, 2),
        heading.reshape(-1, n_steps),
        np.broadcast_to(length_m, lead).reshape(-1),
        np.broadcast_to(width_m, lead).reshape(-1),
    )
