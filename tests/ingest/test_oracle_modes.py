"""The oracle's reduction with draws built here: frequencies, support, determinism, the factorized identity.

Continuations are assembled from known outcomes (an AV outcome and a traffic outcome per draw, with
counts chosen by the test), so the right answer is known without the simulator: the mode
probabilities must be the outcomes' shares, the recorded future (one more draw) must lie within the
support, and where the joint factorizes the planner's control must cost every candidate as the joint.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ingest.oracle_forecasts import forecast_many, oracle_forecast
from ingest.oracle_modes import dependence, kmedoids, reduce_continuations, within_support
from planner.candidates import generate_candidates
from planner.config import PlannerConfig
from planner.evaluate import score_and_decide
from planner.settings import study_settings
from records.scenario import CURRENT_STEP
from scenarios.strata import Stratum
from tests.support.scenes import FUTURE_T_S, Scene, along_m, make_scene, mover_path_m, travelled_m

AV_ACCEL_MPS2 = (-2.5, 1.0)  # AV outcome 0 brakes, 1 goes
# Traffic outcomes: (crosser yields, leader acceleration)
TRAFFIC_OUTCOMES = ((True, -1.0), (False, 0.0), (False, 1.0))


@pytest.fixture(scope="module")
def scene() -> Scene:
    return make_scene("oracle-scene", Stratum.CONVERGING_SINGLE_ROUTE, 5)


def outcome_paths(scene: Scene, av: int, traffic: int) -> np.ndarray:
    """(N, 60, 2) future of every agent for one (AV outcome, traffic outcome)."""
    route = scene.scenario.routes[0].centerline_m
    av_xy = along_m(route, travelled_m(scene.av_speed_mps, AV_ACCEL_MPS2[av], FUTURE_T_S))
    yields, leader = TRAFFIC_OUTCOMES[traffic]
    others = [mover_path_m(m, leader if k == 0 else 0.0, yields) for k, m in enumerate(scene.movers)]
    return np.stack([av_xy, *others])


def draws(scene: Scene, counts: dict[tuple[int, int], int], noise_m: float = 0.0, seed: int = 0):
    """(xy (D, N, 60, 2), valid, outcome pair of each draw) with `counts` draws of each outcome pair."""
    rng = np.random.default_rng(seed)
    pairs = [pair for pair, n in sorted(counts.items()) for _ in range(n)]
    rng.shuffle(pairs)
    xy = np.stack([outcome_paths(scene, a, t) for a, t in pairs])
    xy = xy + rng.uniform(-noise_m, noise_m, xy.shape)
    return xy, np.ones(xy.shape[:3], dtype=bool), pairs


def start(scene: Scene) -> np.ndarray:
    return scene.scenario.history_xy_m[:, CURRENT_STEP]


def product_counts(scale: int = 1) -> dict[tuple[int, int], int]:
    """AV shares (1/4, 3/4) times traffic shares (1/2, 1/4, 1/4), exactly: 48 draws per scale."""
    av, traffic = (12, 36), (24, 12, 12)
    return {(a, t): scale * av[a] * traffic[t] // 48 for a in range(2) for t in range(3)}


def outcome_shares(modes, pairs) -> dict[tuple[int, int], float]:
    """Summed probability of the modes holding each outcome pair; asserts every mode holds one pair."""
    shares: dict[tuple[int, int], float] = {}
    for m in range(6):
        members = {pairs[d] for d in np.flatnonzero(modes.labels == m)}
        assert len(members) <= 1, f"mode {m} mixes outcomes {members}"
        if members:
            pair = members.pop()
            shares[pair] = shares.get(pair, 0.0) + float(modes.joint.probs[m])
        else:
            assert modes.joint.probs[m] == 0.0
    return shares


def test_mode_probabilities_are_the_outcome_shares(scene: Scene) -> None:
    counts = {(0, 0): 128, (1, 1): 96, (1, 2): 32}
    xy, valid, pairs = draws(scene, counts)
    modes = reduce_continuations(xy, valid, start(scene))
    np.testing.assert_array_equal(modes.joint.probs, [0.5, 0.375, 0.125, 0.0, 0.0, 0.0])
    # with noise the six clusters split outcomes further, but never mix them: shares still add up
    noisy, _, noisy_pairs = draws(scene, counts, noise_m=0.05, seed=2)
    shares = outcome_shares(reduce_continuations(noisy, valid, start(scene)), noisy_pairs)
    assert shares == {pair: n / 256 for pair, n in counts.items()}


@settings(max_examples=15, deadline=None)
@given(
    st.lists(st.integers(1, 40), min_size=1, max_size=6),
    st.integers(0, 2**16),
    st.sampled_from([0.0, 0.02]),
)
def test_probabilities_match_frequencies_for_any_counts(
    scene: Scene, sizes: list[int], seed: int, noise_m: float
) -> None:
    pairs = [(a, t) for a in range(2) for t in range(3)][: len(sizes)]
    counts = dict(zip(pairs, sizes, strict=True))
    xy, valid, drawn = draws(scene, counts, noise_m=noise_m, seed=seed)
    modes = reduce_continuations(xy, valid, start(scene))
    shares = outcome_shares(modes, drawn)
    assert shares.keys() == counts.keys()
    for pair, n in counts.items():
        assert shares[pair] == pytest.approx(n / sum(sizes), abs=1e-12)
    if noise_m == 0.0:  # distinct outcomes, at most six: one mode each
        expected = sorted((n / sum(sizes) for n in sizes), reverse=True) + [0.0] * (6 - len(sizes))
        np.testing.assert_allclose(modes.joint.probs, expected, atol=1e-15)
    assert np.all(modes.marginal.traffic_probs.sum(axis=1) == pytest.approx(1.0))


def test_recorded_future_lies_within_the_support_and_a_foreign_one_does_not(scene: Scene) -> None:
    xy, valid, _ = draws(scene, {(0, 0): 60, (1, 1): 60, (1, 2): 20}, noise_m=0.1, seed=3)
    modes = reduce_continuations(xy[1:], valid[1:], start(scene))  # draw 0 held out: the "recorded" one
    observed = np.random.default_rng(1).uniform(size=valid[0].shape) > 0.3
    observed[0] = True
    assert within_support(modes, xy[0], observed)
    foreign = outcome_paths(scene, 0, 2) + 0.0  # AV brakes while the crosser goes: never drawn
    assert not within_support(modes, foreign, observed)


def test_the_reduction_is_deterministic_and_independent_of_workers(scene: Scene) -> None:
    xy, valid, _ = draws(scene, product_counts(4), noise_m=0.3, seed=7)
    a = reduce_continuations(xy, valid, start(scene))
    b = reduce_continuations(xy.copy(), valid.copy(), start(scene))
    for field in ("av_xy_m", "traffic_xy_m", "probs"):
        assert np.array_equal(getattr(a.joint, field), getattr(b.joint, field))
    assert np.array_equal(a.marginal.traffic_probs, b.marginal.traffic_probs)

    class Fixed:
        def free_futures(self, scenario, n_draws, seed):
            noise = np.random.default_rng(seed).normal(0.0, 0.2, xy[:n_draws].shape)
            return xy[:n_draws] + noise, np.zeros(valid[:n_draws].shape), valid[:n_draws]

    scenes = [scene.scenario, scene.scenario]
    one = list(forecast_many(Fixed(), scenes, 64, 11, workers=1))
    two = list(forecast_many(Fixed(), scenes, 64, 11, workers=2))
    for x, y in zip(one, two, strict=True):
        assert np.array_equal(x.joint.traffic_xy_m, y.joint.traffic_xy_m)
        assert np.array_equal(x.joint.probs, y.joint.probs)
        assert x.dependence == y.dependence


def test_mutual_information_is_zero_for_a_product_and_the_entropy_for_a_function() -> None:
    a = np.repeat([0, 1], [12, 36])
    t = np.concatenate([np.repeat([0, 1, 2], [6, 3, 3]), np.repeat([0, 1, 2], [18, 9, 9])])
    independent = dependence(a, t)
    assert independent.mutual_information_bits == pytest.approx(0.0, abs=1e-12)
    coupled = dependence(a, a)
    assert coupled.mutual_information_bits == pytest.approx(coupled.av_entropy_bits)
    h = -(0.25 * np.log2(0.25) + 0.75 * np.log2(0.75))
    assert coupled.av_entropy_bits == pytest.approx(h)


def test_kmedoids_recovers_separated_groups_with_empty_clusters_for_duplicates() -> None:
    points = np.array([0.0, 0.0, 0.0, 10.0, 10.0])
    dist = np.abs(points[:, None] - points[None, :])[None]
    clusters = kmedoids(dist, 6)
    labels = clusters.labels[0]
    assert len(set(labels[:3])) == 1 and len(set(labels[3:])) == 1 and labels[0] != labels[3]
    assert len(np.unique(labels)) == 2  # four of the six clusters stay empty


def _decisions(scene: Scene, counts: dict[tuple[int, int], int]):
    xy, valid, _ = draws(scene, counts)
    modes = reduce_continuations(xy, valid, start(scene))
    config = PlannerConfig()
    candidates = generate_candidates(scene.scenario, config)
    settings_ = study_settings()
    _, decisions = score_and_decide(
        scene.scenario, candidates, modes.joint, modes.marginal, 1e6, settings_, config, fixed_mode=None
    )
    return modes, decisions


def test_where_the_joint_factorizes_the_control_costs_every_candidate_as_the_joint(scene: Scene) -> None:
    modes, decisions = _decisions(scene, product_counts())
    np.testing.assert_array_equal(
        np.sort(modes.joint.probs), np.sort([c / 48 for c in product_counts().values()])
    )
    assert modes.dependence.mutual_information_bits == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(decisions.candidate_cost[:, 1], decisions.candidate_cost[:, 0], atol=1e-9)
    assert not decisions.cost_changed.any()


def test_with_a_deterministic_av_the_control_weights_equal_the_joint_weights(scene: Scene) -> None:
    _, decisions = _decisions(scene, {(1, 0): 20, (1, 1): 12, (1, 2): 16})
    np.testing.assert_allclose(decisions.weights[:, 1], decisions.weights[:, 0], atol=1e-12)
    assert not decisions.cost_changed.any()


def test_where_the_traffic_answers_the_av_the_control_changes_costs(scene: Scene) -> None:
    modes, decisions = _decisions(scene, {(0, 0): 24, (1, 2): 24})  # the crosser yields iff the AV brakes
    assert modes.dependence.mutual_information_bits == pytest.approx(1.0)
    assert decisions.cost_changed.any()


def test_oracle_forecast_refuses_continuations_of_the_wrong_shape(scene: Scene) -> None:
    class Short:
        def free_futures(self, scenario, n_draws, seed):
            xy = np.zeros((n_draws, scenario.n_agents - 1, 60, 2))
            return xy, xy[..., 0], np.ones(xy.shape[:3], dtype=bool)

    with pytest.raises(ValueError, match="continuations have shape"):
        oracle_forecast(Short(), scene.scenario, 8, 0)
