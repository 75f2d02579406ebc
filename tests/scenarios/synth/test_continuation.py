"""Continuing the synthetic world from t = 49: held-AV rollouts, free continuations, coupling marginals."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from records.scenario import Scenario
from scenarios.av2_reader import load_scenario
from scenarios.synth import continuation as cont
from scenarios.synth import decisions as dec
from scenarios.synth.rollout import SyntheticRollouts, is_synthetic_world
from scenarios.synth.scene import compose_scene
from scenarios.synth.traffic import N_FUTURE_STEPS, PATH_SPACING_M, STEP_S, positions
from scenarios.synth.world import write_synthetic_world

STORAGE_TOL_M = 5e-4  # positions are stored rounded to 0.1 mm in the city frame


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[Scenario]]:
    root = tmp_path_factory.mktemp("continuation")
    write_synthetic_world(root, 0, 10, 7, progress=False)
    return root, [load_scenario(folder) for folder in sorted((root / "val").iterdir())]


def _recorded_av(scenario: Scenario, c: int) -> tuple[np.ndarray, np.ndarray]:
    return (
        np.repeat(scenario.future_xy_m[:1], c, axis=0),
        np.repeat(scenario.future_heading_rad[:1], c, axis=0),
    )


def test_held_recorded_av_reproduces_the_recorded_future(world: tuple[Path, list[Scenario]]) -> None:
    root, scenarios = world
    assert is_synthetic_world(root)
    rollouts = SyntheticRollouts(root)
    compared = 0
    for scenario in scenarios:
        traffic = rollouts.reactive_traffic(scenario, *_recorded_av(scenario, 3))
        assert traffic.rule == "synthetic_world"
        assert traffic.xy_m.shape == (3, scenario.n_traffic, N_FUTURE_STEPS, 2)
        seen = scenario.future_valid[1:]
        assert np.all(traffic.valid[:, seen])  # a recorded actor is on the map
        error = np.hypot(*(traffic.xy_m - scenario.future_xy_m[1:]).transpose(3, 0, 1, 2))
        assert np.all(error[:, seen] < STORAGE_TOL_M)
        turn = np.angle(np.exp(1j * (traffic.heading_rad - scenario.future_heading_rad[1:])))
        assert np.all(np.abs(turn[:, seen]) < 1e-4)
        compared += int(seen.sum())
    assert compared > 500


def _stopping_candidate(scenario: Scenario, decel_mps2: float) -> tuple[np.ndarray, np.ndarray]:
    """The AV braking along its recorded path until it stands (1, 60, 2) and its headings."""
    path = np.concatenate([[[0.0, 0.0]], scenario.future_xy_m[0]])
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])
    v0 = scenario.av_speed_mps
    t = STEP_S * np.arange(1, N_FUTURE_STEPS + 1)
    s = np.where(t < v0 / decel_mps2, v0 * t - 0.5 * decel_mps2 * t**2, v0**2 / (2 * decel_mps2))
    xy = np.stack([np.interp(s, arc, path[:, 0]), np.interp(s, arc, path[:, 1])], axis=1)
    return xy[None], np.zeros((1, N_FUTURE_STEPS))


def test_a_stopping_av_leaves_traffic_that_does_not_interact_with_it_as_recorded(
    world: tuple[Path, list[Scenario]],
) -> None:
    root, scenarios = world
    rollouts = SyntheticRollouts(root)
    outside = inside_changed = 0
    for scenario in scenarios:
        traffic = rollouts.reactive_traffic(scenario, *_stopping_candidate(scenario, 4.0))
        regen = rollouts.start_state(scenario.scenario_id)
        linked = cont.av_component(regen.snapshot.tables)
        agents = np.array([regen.agent_of_track[t] for t in scenario.track_ids[1:]], dtype=int)
        seen = scenario.future_valid[1:]
        error = np.hypot(*(traffic.xy_m[0] - scenario.future_xy_m[1:]).transpose(2, 0, 1))
        for a, agent in enumerate(agents):
            if not linked[agent]:
                assert np.all(error[a, seen[a]] < STORAGE_TOL_M)
                outside += 1
            elif np.any(error[a, seen[a]] > 0.5):
                inside_changed += 1
    assert outside > 5 and inside_changed > 0  # both kinds occur, so the check can fail


def _undecided_scene() -> tuple[cont.Snapshot, int]:
    """A composed scene with an AV conflict still uncommitted at t = 49 whose choice moves the partner."""
    for seed in range(400):
        rng = np.random.default_rng(seed)
        scene = compose_scene(rng)
        if scene.variant != "conflict":
            continue
        snap = cont.run_history(list(scene.plans), scene.network, 1.0, rng)
        tb = snap.tables
        for p in np.flatnonzero(tb.c_av & ~snap.committed[0]):
            base = cont.future_decisions(snap, 0.0, np.random.default_rng(0))
            y = np.repeat(base.yields, 2, 0)
            y[0, p], y[1, p] = True, False
            s, _ = cont.run_future(snap, dec.Decisions(y, np.zeros_like(y)))
            if s[1, tb.ci[p], -1] - s[0, tb.ci[p], -1] > 2.0:
                return snap, int(p)
    raise AssertionError("no undecided AV conflict in 400 scenes")


@pytest.fixture(scope="module")
def undecided() -> tuple[cont.Snapshot, int]:
    return _undecided_scene()


def test_free_continuations_are_deterministic_per_seed_and_differ_across_draws(
    undecided: tuple[cont.Snapshot, int],
) -> None:
    snap, p = undecided
    runs = [
        cont.run_future(snap, cont.future_decisions(snap, 0.5, np.random.default_rng(seed), 64))
        for seed in (3, 3, 4)
    ]
    assert np.array_equal(runs[0][0], runs[1][0]) and not np.array_equal(runs[0][0], runs[2][0])
    partner_end = runs[0][0][:, snap.tables.ci[p], -1]
    assert partner_end.max() - partner_end.min() > 1.0


def test_the_world_future_is_a_draw_of_the_free_distribution(undecided: tuple[cont.Snapshot, int]) -> None:
    """A free draw with the world's own future stream is exactly the world's future."""
    snap, _ = undecided
    world = cont.run_future(snap, cont.future_decisions(snap, 1.0, np.random.default_rng(11)))
    again = cont.run_future(snap, cont.future_decisions(snap, 1.0, np.random.default_rng(11)))
    assert np.array_equal(world[0], again[0])
    held = cont.run_future(snap, cont.future_decisions(snap, 1.0, np.random.default_rng(11)), world[0][:, 0])
    assert np.allclose(held[0], world[0], atol=1e-9)


def test_coupling_changes_the_dependence_not_the_marginals(undecided: tuple[cont.Snapshot, int]) -> None:
    """P(partner gives way to the AV) and P(AV goes) at coupling 0 and 1 agree within sampling error."""
    snap, p = undecided
    n_draws, partner = 4000, snap.tables.ci[p]
    at = {}
    for coupling, seed in ((0.0, 21), (1.0, 22)):
        choices = dec.av_choices(
            snap.tables, cont.future_decisions(snap, coupling, np.random.default_rng(seed), n_draws)
        )
        at[coupling] = choices
    assert not at[0.0].responsive[:, partner].any() and at[1.0].responsive[:, partner].all()
    assert np.array_equal(at[1.0].yields_to_av[:, partner], at[1.0].av_goes[:, partner])
    for field in ("yields_to_av", "av_goes"):
        p0, p1 = (getattr(at[c], field)[:, partner].mean() for c in (0.0, 1.0))
        pooled = 0.5 * (p0 + p1)
        assert 0.02 < pooled < 0.98  # undecided: both answers occur
        assert abs(p0 - p1) < 4.0 * np.sqrt(pooled * (1 - pooled) * 2 / n_draws)
    # the dependence: at coupling 1 the partner's answer follows the AV's choice, at 0 it does not
    agree0 = np.mean(at[0.0].yields_to_av[:, partner] == at[0.0].av_goes[:, partner])
    assert agree0 < 0.95


def test_a_responsive_partner_answers_the_held_av(undecided: tuple[cont.Snapshot, int]) -> None:
    """Held to a stop, the AV is given way to less (the partner goes further) than held going on."""
    snap, p = undecided
    partner = snap.tables.ci[p]
    choices = cont.future_decisions(snap, 1.0, np.random.default_rng(5)).repeat(2)
    s0, v0 = float(snap.state.s_m[0, 0]), float(snap.state.v_mps[0, 0])
    t = STEP_S * np.arange(1, N_FUTURE_STEPS + 1)
    stop = s0 + np.where(t < v0 / 4.0, v0 * t - 2.0 * t**2, v0**2 / 8.0)
    go = s0 + v0 * t
    s, _ = cont.run_future(snap, choices, np.stack([stop, go]))
    assert s[0, partner, -1] > s[1, partner, -1] + 1.0


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), frac=st.floats(0.0, 1.0))
def test_projection_inverts_the_path_positions(seed: int, frac: float) -> None:
    rng = np.random.default_rng(seed)
    scene = compose_scene(rng)
    tables = cont.run_history(list(scene.plans), scene.network, 1.0, rng).tables
    end = tables.path_end_m[0]
    s = np.clip(frac * 0.8 * end + np.arange(N_FUTURE_STEPS) * 0.7, 0.0, end - PATH_SPACING_M)
    xy, _, _ = positions(
        tables, np.broadcast_to(s, (tables.n, N_FUTURE_STEPS)), np.zeros((tables.n, N_FUTURE_STEPS))
    )
    back = cont.project_onto_path(scene.plans[0].path_m, xy[0], float(s[0]), ahead_m=end)
    assert np.allclose(back, s, atol=1e-6)
