"""The synthetic simulator's fast paths give the oracle's floats exactly (`tests/oracles/synth_dynamics.py`).

The shortcuts (per-scene constants, the conflict term at the smallest virtual gap, a held AV's
stopping tests for all steps at once, block-pruned projection, one rollout per distinct held AV,
normals of all paths in one gradient) must change no bit: reactive outcomes and the known-truth
oracle are compared across versions and runs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from records.scenario import Scenario
from scenarios.av2_reader import load_scenario
from scenarios.synth import continuation as cont
from scenarios.synth import geometry as geo
from scenarios.synth.rollout import SyntheticRollouts
from scenarios.synth.scene import compose_scene
from scenarios.synth.traffic import N_FUTURE_STEPS, STEP_S
from scenarios.synth.world import write_synthetic_world
from tests.oracles import synth_dynamics as oracle


def _scene_snapshot(seed: int) -> cont.Snapshot:
    rng = np.random.default_rng(seed)
    scene = compose_scene(rng)
    return cont.run_history(list(scene.plans), scene.network, 1.0, rng)


def _held_profiles(snapshot: cont.Snapshot, b: int, seed: int) -> np.ndarray:
    """(B, 60) AV arc lengths: braking to a stop, cruising, accelerating, with random strengths."""
    rng = np.random.default_rng(seed)
    s0, v0 = float(snapshot.state.s_m[0, 0]), float(snapshot.state.v_mps[0, 0])
    t = STEP_S * np.arange(1, N_FUTURE_STEPS + 1)
    accel = rng.uniform(-6.0, 2.0, b)[:, None]
    v = np.maximum(v0 + accel * t, 0.0)
    return s0 + np.cumsum(v * STEP_S, axis=1)


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 5_000))
def test_free_and_held_futures_equal_the_per_pair_oracle(seed: int) -> None:
    snap = _scene_snapshot(seed)
    choices = cont.future_decisions(snap, 1.0, np.random.default_rng(seed), 4)
    for held in (None, _held_profiles(snap, 4, seed)):
        fast = cont.run_future(snap, choices, held)
        slow = oracle.run_future(snap, choices, held)
        assert np.array_equal(fast[0], slow[0]) and np.array_equal(fast[1], slow[1])


def test_the_oracle_comparison_can_fail() -> None:
    """A held AV that stops moves responsive partners: the futures differ (so equality means something)."""
    for seed in range(200):
        snap = _scene_snapshot(seed)
        if not (snap.tables.c_av.any() and len(snap.tables.fi)):
            continue
        choices = cont.future_decisions(snap, 1.0, np.random.default_rng(seed), 2)
        held = _held_profiles(snap, 2, seed)
        held[0] = float(snap.state.s_m[0, 0])  # standing still
        s, _ = oracle.run_future(snap, choices, held)
        if not np.array_equal(s[0, 1:], s[1, 1:]):
            return
    raise AssertionError("no scene where the held AV moves anybody")


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 5_000), spread=st.floats(0.0, 6.0))
def test_projection_equals_the_exhaustive_search(seed: int, spread: float) -> None:
    rng = np.random.default_rng(seed)
    scene = compose_scene(rng)
    path = scene.plans[0].path_m
    base = path[rng.integers(0, len(path), 300)]
    points = base + rng.normal(0.0, spread + 1e-3, base.shape)
    s_from = float(rng.uniform(0.0, 0.5 * (len(path) - 1) * 0.5))
    fast = cont.project_onto_path(path, points.reshape(3, 100, 2), s_from)
    assert np.array_equal(fast, oracle.project_onto_path(path, points.reshape(3, 100, 2), s_from))


@settings(max_examples=40, deadline=None)
@given(lengths=st.lists(st.integers(2, 40), min_size=1, max_size=6), seed=st.integers(0, 10_000))
def test_joined_normals_equal_each_polylines_own(lengths: list[int], seed: int) -> None:
    rng = np.random.default_rng(seed)
    lines = [np.cumsum(rng.normal(0.0, 1.0, (k, 2)), axis=0) for k in lengths]
    joined = geo.left_normals_joined(lines)
    assert np.array_equal(joined, np.concatenate([geo.left_normals(p) for p in lines]))


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[Scenario]]:
    root = tmp_path_factory.mktemp("fast_paths")
    write_synthetic_world(root, 0, 4, 11, progress=False)
    return root, [load_scenario(folder) for folder in sorted((root / "val").iterdir())]


def test_duplicate_candidates_get_the_rollout_each_would_get_alone(
    world: tuple[Path, list[Scenario]],
) -> None:
    root, scenarios = world
    rollouts = SyntheticRollouts(root)
    for scenario in scenarios:
        frame_xy = scenario.future_xy_m[0]
        # the recorded AV, the same again, and the AV standing still: two distinct held profiles
        xy = np.stack([frame_xy, frame_xy, np.zeros_like(frame_xy)])
        heading = np.zeros((3, N_FUTURE_STEPS))
        batch = rollouts.reactive_traffic(scenario, xy, heading)
        for c in range(3):
            alone = rollouts.reactive_traffic(scenario, xy[c : c + 1], heading[c : c + 1])
            assert np.array_equal(batch.xy_m[c], alone.xy_m[0])
            assert np.array_equal(batch.heading_rad[c], alone.heading_rad[0])
            assert np.array_equal(batch.valid[c], alone.valid[0])
