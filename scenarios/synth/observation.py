"""What the sensor recorded: range limits, lost and re-acquired tracks, dropped frames, track ids.

Recorded AV2 futures are partial (about 70% of future actor/time pairs observed); this module cuts the
simulated ground truth the same way: an actor is seen only within sensor range of the AV, a track can
be lost (the remainder, if re-acquired, becomes a new TRACK_FRAGMENT with a new id), and single frames
drop out. The AV is always fully observed; one fully observed vehicle becomes the focal track.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from records.arrays import NDArrayBool, NDArrayInt
from scenarios.synth.traffic import N_STEPS, AgentPlan, SimResult

CURRENT_STEP = 49
SENSOR_RANGE_M = (70.0, 120.0)
TRACK_LOSS_PER_STEP = 0.014
DROPPED_FRAME_SHARE = 0.03
REACQUIRE_SHARE = 0.5
MIN_TRACK_STEPS = 5
SCORED_RADIUS_M = 40.0


@dataclass(frozen=True)
class RecordedTrack:
    """One recorded track: which agent it follows and at which steps (av2 category value)."""

    track_id: str
    agent: int  # index into the simulation's agents
    steps: NDArrayInt  # (S,) observed steps, ascending
    category: int  # av2 TrackCategory value


def _track_id_maker(rng: np.random.Generator):
    """Numeric ids like AV2's, with an occasional non-numeric one (readers must not assume ints)."""
    counter = [int(rng.integers(10_000, 900_000))]

    def make() -> str:
        counter[0] += int(rng.integers(1, 60))
        if rng.random() < 0.08:
            return f"obj-{counter[0]:x}"
        return str(counter[0])

    return make


def focal_candidates(plans: Sequence[AgentPlan]) -> NDArrayBool:
    """(N,) agents that may become the focal track: moving vehicles and buses."""
    return np.array([p.kind in ("vehicle", "bus") and not p.held for p in plans])


def record_tracks(
    sim: SimResult, is_vehicle: NDArrayBool, rng: np.random.Generator
) -> tuple[list[RecordedTrack], str]:
    """Cut each agent's ground truth into recorded tracks; returns (tracks, focal track id)."""
    n = int(sim.xy_m.shape[0])
    distance_m = np.hypot(*(sim.xy_m - sim.xy_m[:1]).transpose(2, 0, 1))  # (N, T)
    in_range = distance_m < rng.uniform(*SENSOR_RANGE_M, n)[:, None]
    visible = in_range & sim.on_map
    # focal track: a vehicle seen throughout and close to the AV at t = 49
    candidates = np.flatnonzero(is_vehicle & (np.arange(n) > 0) & visible.all(axis=1))
    if candidates.size == 0:
        candidates = np.flatnonzero(is_vehicle & (np.arange(n) > 0))
    focal = int(candidates[np.argmin(distance_m[candidates, CURRENT_STEP])]) if candidates.size else 0

    make_id = _track_id_maker(rng)
    tracks = [RecordedTrack("AV", 0, np.arange(N_STEPS), 1)]
    focal_id = "AV"
    for agent in range(1, n):
        if agent == focal:
            track_id = make_id()
            tracks.append(RecordedTrack(track_id, agent, np.arange(N_STEPS), 3))
            focal_id = track_id
            continue
        seen = visible[agent] & (rng.random(N_STEPS) > DROPPED_FRAME_SHARE)
        # a lost track: the tracker drops the object at a random step; maybe re-acquired later
        loss = rng.random(N_STEPS) < TRACK_LOSS_PER_STEP
        pieces = []
        if loss.any():
            cut = int(np.argmax(loss))
            pieces.append(np.flatnonzero(seen[:cut]))
            if rng.random() < REACQUIRE_SHARE:
                gap = int(rng.integers(5, 25))
                pieces.append(np.flatnonzero(seen[cut + gap :]) + cut + gap)
        else:
            pieces.append(np.flatnonzero(seen))
        for k, steps in enumerate(pieces):
            if steps.size < MIN_TRACK_STEPS:
                continue
            full = steps.size == N_STEPS
            near = distance_m[agent, CURRENT_STEP] < SCORED_RADIUS_M
            category = 0 if (k > 0 or steps.size < 20) else (2 if full and near else 1)
            tracks.append(RecordedTrack(make_id(), agent, steps, category))
    return tracks, focal_id
