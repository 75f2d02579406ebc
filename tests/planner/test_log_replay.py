"""IDM log replay: exact log replay without interaction, IDM following of a stopping AV, vectorization."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner import log_replay
from planner.candidates import generate_candidates
from planner.config import PlannerConfig
from planner.geometry import box_tracks, path_headings_rad, sat_overlap_gap
from planner.idm import idm_acceleration_mps2
from planner.log_replay import LogReplayParams, idm_log_replay, log_replay_rollout, reactive_actors
from records.scenario import N_FUTURE_STEPS, STEP_S, ActorType, Scenario
from tests.planner.factories import make_scenario

CONFIG = PlannerConfig()
T_S = STEP_S * np.arange(1, N_FUTURE_STEPS + 1)


def queue_scene() -> Scenario:
    """AV at 10 m/s heading +x; two followers behind it, a pedestrian, a parked car, a short track."""
    scenario = make_scenario(
        10.0,
        actors=[
            ((-15.0, 0.0), (10.0, 0.0), ActorType.VEHICLE),  # follower 1
            ((-30.0, 0.0), (10.0, 0.0), ActorType.VEHICLE),  # follower 2
            ((25.0, -6.0), (0.0, 1.2), ActorType.PEDESTRIAN),
            ((30.0, 6.0), (0.0, 0.0), ActorType.VEHICLE),  # parked
            ((-60.0, 0.0), (10.0, 0.0), ActorType.VEHICLE),  # logged for 0.5 s only
        ],
    )
    valid = scenario.future_valid.copy()
    valid[5, 5:] = False
    return dataclasses.replace(scenario, future_valid=valid)


def straight_av(x_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Candidates (C, 60, 2) along +x at positions x_m (C, 60), heading 0."""
    xy = np.stack([x_m, np.zeros_like(x_m)], axis=-1)
    return xy, np.zeros(x_m.shape)


def braking_x_m(speed_mps: float, decel_mps2: float) -> np.ndarray:
    """(60,) positions of a vehicle braking to a standstill from the origin."""
    t = np.minimum(T_S, speed_mps / decel_mps2)
    return speed_mps * t - 0.5 * decel_mps2 * t**2


def logged_equal(scenario: Scenario, xy: np.ndarray, heading: np.ndarray) -> bool:
    """Every valid logged step of every traffic actor reproduced exactly, for every candidate."""
    valid = scenario.future_valid[1:]
    return bool(
        np.array_equal(xy[:, valid], np.broadcast_to(scenario.future_xy_m[1:][valid], xy[:, valid].shape))
        and np.array_equal(
            heading[:, valid],
            np.broadcast_to(scenario.future_heading_rad[1:][valid], heading[:, valid].shape),
        )
    )


def test_reactive_actors_are_moving_vehicles_with_enough_log() -> None:
    assert reactive_actors(queue_scene()).tolist() == [True, True, False, False, False]


def test_far_candidate_and_logged_candidate_reproduce_the_log_exactly() -> None:
    scenario = queue_scene()
    logged = scenario.future_xy_m[0]
    far = np.stack([logged + 500.0, logged + np.array([0.0, -500.0])])
    xy, heading = np.concatenate([far, logged[None]]), np.zeros((3, N_FUTURE_STEPS))
    traffic = idm_log_replay(scenario, xy, heading)
    assert traffic.rule == "idm_log_replay"
    assert traffic.xy_m.shape == (3, scenario.n_traffic, N_FUTURE_STEPS, 2)
    assert np.array_equal(traffic.valid, np.broadcast_to(scenario.future_valid[1:], traffic.valid.shape))
    assert logged_equal(scenario, traffic.xy_m, traffic.heading_rad)


def test_stopping_candidate_stops_the_queue_without_overlap() -> None:
    scenario = queue_scene()
    xy, heading = straight_av(braking_x_m(10.0, 4.0)[None])  # stops 12.5 m ahead within 2.5 s
    result = log_replay_rollout(scenario, xy, heading)
    traffic = result.traffic
    lag = result.lag_m[0]
    follower_1, follower_2 = traffic.xy_m[0, 0, :, 0], traffic.xy_m[0, 1, :, 0]
    # Both followers fall behind their (constant 10 m/s) logs; the first creeps to a standstill
    # (IDM approaches its minimum gap asymptotically), the one behind it slows too (chain).
    assert lag[0, -1] > 20.0 and lag[1, -1] > 20.0
    assert np.all(np.diff(lag, axis=1) >= 0)  # never ahead of the log: lag only grows
    speed_1 = np.abs(np.diff(follower_1)) / STEP_S
    speed_2 = np.abs(np.diff(follower_2)) / STEP_S
    assert speed_1[-1] < 0.5 and speed_2[-1] < 1.5
    # Behind the AV and behind each other at every step: bumper gaps > 0, boxes never overlap.
    half = 0.5 * CONFIG.av_footprint_m[0]
    assert np.all(xy[0, :, 0] - half - (follower_1 + half) > 0.0)
    assert np.all(follower_1 - half - (follower_2 + half) > 0.0)
    av = box_tracks(xy[0][None], heading, *CONFIG.av_footprint_m)
    queue = box_tracks(
        traffic.xy_m[0, :2], traffic.heading_rad[0, :2], *CONFIG.footprints_m[ActorType.VEHICLE]
    )
    overlap_av, _ = sat_overlap_gap(av, queue)
    overlap_queue, _ = sat_overlap_gap(
        box_tracks(traffic.xy_m[0, :1], traffic.heading_rad[0, :1], *CONFIG.footprints_m[0]),
        box_tracks(traffic.xy_m[0, 1:2], traffic.heading_rad[0, 1:2], *CONFIG.footprints_m[0]),
    )
    assert not overlap_av.any() and not overlap_queue.any()
    # The follower brakes first, the one behind it only once the first deviates (chain).
    assert np.argmax(lag[0] > 0) < np.argmax(lag[1] > 0)
    # Actors the rule cannot model replay the log.
    valid = scenario.future_valid[1:]
    for a in (2, 3, 4):
        assert np.array_equal(traffic.xy_m[0, a][valid[a]], scenario.future_xy_m[1 + a][valid[a]])
        assert np.array_equal(traffic.valid[0, a], valid[a])
        assert not result.lag_m[0, a].any()


def test_a_candidate_ahead_of_the_logged_av_changes_nothing() -> None:
    """Traffic never goes faster than its log, so a faster AV leaves the followers on their logs."""
    scenario = queue_scene()
    xy, heading = straight_av((12.0 * T_S)[None])
    traffic = idm_log_replay(scenario, xy, heading)
    assert logged_equal(scenario, traffic.xy_m, traffic.heading_rad)


def test_reacting_vehicle_keeps_its_path_and_box_lifetime() -> None:
    scenario = queue_scene()
    xy, heading = straight_av(braking_x_m(10.0, 3.0)[None])
    traffic = idm_log_replay(scenario, xy, heading)
    assert np.allclose(traffic.xy_m[0, :2, :, 1], 0.0) and np.allclose(traffic.heading_rad[0, :2], 0.0)
    assert np.array_equal(traffic.valid[0], scenario.future_valid[1:])


def test_deterministic() -> None:
    scenario = queue_scene()
    xy, heading = straight_av(np.stack([braking_x_m(10.0, a) for a in (1.0, 2.0, 4.0)]))
    first, second = log_replay_rollout(scenario, xy, heading), log_replay_rollout(scenario, xy, heading)
    assert np.array_equal(first.traffic.xy_m, second.traffic.xy_m)
    assert np.array_equal(first.lag_m, second.lag_m)


@settings(max_examples=15, deadline=None)
@given(
    decel=st.lists(st.floats(0.5, 6.0), min_size=1, max_size=4),
    lateral=st.lists(st.floats(-3.0, 3.0), min_size=4, max_size=4),
)
def test_vectorized_over_candidates_equals_one_at_a_time(decel: list[float], lateral: list[float]) -> None:
    scenario = queue_scene()
    x = np.stack([braking_x_m(10.0, a) for a in decel])
    y = np.asarray(lateral[: len(decel)])[:, None] * np.minimum(T_S / 3.0, 1.0)[None]
    xy = np.stack([x, y], axis=-1)
    heading = path_headings_rad(xy, np.zeros(2), 0.0)
    together = log_replay_rollout(scenario, xy, heading)
    for c in range(len(decel)):
        alone = log_replay_rollout(scenario, xy[c : c + 1], heading[c : c + 1])
        assert np.array_equal(together.traffic.xy_m[c], alone.traffic.xy_m[0])
        assert np.array_equal(together.traffic.heading_rad[c], alone.traffic.heading_rad[0])
        assert np.array_equal(together.lag_m[c], alone.lag_m[0])
    assert np.all(np.diff(together.lag_m, axis=-1) >= 0)


def test_idm_free_road_and_standstill_identities() -> None:
    kw = dict(min_gap_m=1.0, time_headway_s=1.5, max_accel_mps2=1.0, comfortable_decel_mps2=2.0, exponent=4.0)
    assert idm_acceleration_mps2(10.0, 10.0, np.inf, 0.0, **kw) == 0.0  # at desired speed, no leader
    assert idm_acceleration_mps2(0.0, 10.0, np.inf, 0.0, **kw) == 1.0  # standstill, free road: a_max
    assert idm_acceleration_mps2(0.0, 10.0, 1.0, 0.0, **kw) == 0.0  # standstill at the minimum gap


def test_bad_candidate_shape_is_refused() -> None:
    scenario = queue_scene()
    with pytest.raises(ValueError, match="scn: AV candidates need xy"):
        idm_log_replay(scenario, np.zeros((2, 59, 2)), np.zeros((2, 59)))
    with pytest.raises(ValueError, match="must be > 0"):
        LogReplayParams(time_headway_s=0.0)


def test_real_scenario_end_to_end(real_scenario: Scenario) -> None:
    candidates = generate_candidates(real_scenario, CONFIG)
    result = log_replay_rollout(real_scenario, candidates.xy_m, candidates.heading_rad)
    traffic = result.traffic
    n_cand = len(candidates.candidate_ids)
    assert traffic.xy_m.shape == (n_cand, real_scenario.n_traffic, N_FUTURE_STEPS, 2)
    assert np.array_equal(traffic.valid, np.broadcast_to(real_scenario.future_valid[1:], traffic.valid.shape))
    assert np.isfinite(traffic.xy_m).all() and np.isfinite(traffic.heading_rad).all()
    assert result.reactive.any() and not result.reactive.all()
    assert np.all(np.diff(result.lag_m, axis=-1) >= 0) and not result.lag_m[:, ~result.reactive].any()
    # Pedestrians replay the log.
    pedestrians = real_scenario.actor_type[1:] == ActorType.PEDESTRIAN
    assert pedestrians.any() and not result.reactive[pedestrians].any()
    # The AV candidates moved 500 m away leave every actor on its log.
    far = idm_log_replay(real_scenario, candidates.xy_m + 500.0, candidates.heading_rad)
    assert logged_equal(real_scenario, far.xy_m, far.heading_rad)


def two_lane_scene() -> Scenario:
    """Two vehicles behind the AV: one in its lane, one on a parallel road 40 m to the side."""
    return make_scenario(
        10.0,
        actors=[
            ((-15.0, 0.0), (10.0, 0.0), ActorType.VEHICLE),
            ((-15.0, 40.0), (10.0, 0.0), ActorType.VEHICLE),
        ],
    )


def full_rollout(monkeypatch: pytest.MonkeyPatch) -> None:
    """Turn off both shortcuts of the rollout: it steps from m = 0 and places every reactive vehicle."""
    monkeypatch.setattr(log_replay, "_first_step_off_log", lambda *args: 0)
    monkeypatch.setattr(log_replay, "_never_alongside", lambda *args: False)


@pytest.mark.parametrize("scene", [queue_scene, two_lane_scene])
def test_shortcuts_change_nothing(scene: Callable[[], Scenario], monkeypatch: pytest.MonkeyPatch) -> None:
    """Starting at the AV's first deviation and skipping vehicles never alongside give the full rollout."""
    scenario = scene()
    x = np.stack([braking_x_m(10.0, a) for a in (1.0, 3.0, 6.0)] + [12.0 * T_S])
    x[0] = np.where(T_S < 2.0, 10.0 * T_S, x[0])  # brakes only after 2 s: the rollout may start later
    xy, heading = straight_av(x)
    fast = log_replay_rollout(scenario, xy, heading)
    assert fast.lag_m.max() > 1.0
    full_rollout(monkeypatch)
    full = log_replay_rollout(scenario, xy, heading)
    assert np.array_equal(fast.traffic.xy_m, full.traffic.xy_m)
    assert np.array_equal(fast.traffic.heading_rad, full.traffic.heading_rad)
    assert np.array_equal(fast.lag_m, full.lag_m)


def test_shortcuts_change_nothing_on_the_real_scenario(
    real_scenario: Scenario, monkeypatch: pytest.MonkeyPatch
) -> None:
    candidates = generate_candidates(real_scenario, CONFIG)
    fast = log_replay_rollout(real_scenario, candidates.xy_m, candidates.heading_rad)
    full_rollout(monkeypatch)
    full = log_replay_rollout(real_scenario, candidates.xy_m, candidates.heading_rad)
    assert np.array_equal(fast.traffic.xy_m, full.traffic.xy_m)
    assert np.array_equal(fast.lag_m, full.lag_m)


@settings(max_examples=20, deadline=None)
@given(
    lengths=st.lists(st.integers(3, 12), min_size=1, max_size=4),
    seed=st.integers(0, 2**16),
)
def test_knots_at_interpolates_each_vehicle_between_its_knots(lengths: list[int], seed: int) -> None:
    """`_Knots.at` (all vehicles at once) against np.interp per vehicle and per path."""
    rng = np.random.default_rng(seed)
    paths = []
    for n in lengths:
        arc = np.cumsum(rng.uniform(0.1, 3.0, n)) - 0.1
        arc[0] = 0.0
        paths.append(
            log_replay._Path(arc, rng.normal(size=(n, 2)), rng.normal(size=n), np.zeros(N_FUTURE_STEPS + 1))
        )
    n_paths, n_knots = len(paths), max(lengths)
    projected = tuple(rng.normal(size=(n_paths, n_paths, n_knots)) for _ in range(4))
    knots = log_replay._Knots.of(paths, projected)
    s_j = np.stack([rng.uniform(0.0, p.arc_m[-1], 7) for p in paths], axis=1)  # (7, R)
    s_j[0] = [p.arc_m[len(p.arc_m) // 2] for p in paths]  # exactly at a knot
    s, d, c, sn, heading = knots.at(s_j)
    for j, path in enumerate(paths):
        k = len(path.arc_m)
        assert np.allclose(heading[:, j], np.interp(s_j[:, j], path.arc_m, path.heading_rad))
        for i in range(n_paths):
            s_ij, d_ij, c_ij, sn_ij = (np.interp(s_j[:, j], path.arc_m, f[i, j, :k]) for f in projected)
            assert np.allclose(s[:, i, j], s_ij) and np.allclose(d[:, i, j], d_ij)
            norm = np.hypot(c_ij, sn_ij)
            assert np.allclose(c[:, i, j], c_ij / norm) and np.allclose(sn[:, i, j], sn_ij / norm)
