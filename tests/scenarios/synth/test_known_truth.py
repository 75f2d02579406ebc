"""The known-truth profile: AV interactions open at t = 49, so that worlds at coupling 0 and 1 differ."""

from __future__ import annotations

from math import erf
from pathlib import Path

import numpy as np
import pytest

from records.scenario import ACTOR_RADIUS_M
from scenarios.synth import continuation as cont
from scenarios.synth import decisions as dec
from scenarios.synth import dynamics
from scenarios.synth.known_truth import coupling_sensitive_share, generated_coupling_share
from scenarios.synth.scene import KNOWN_TRUTH_LOOKAHEAD_S, compose_scene
from scenarios.synth.traffic import ARRIVAL_NOISE_S, LOOKAHEAD_S, N_FUTURE_STEPS, STEP_S, Tables
from scenarios.synth.world import scenario_streams, write_synthetic_world

SEED = 3


def test_known_truth_worlds_are_coupling_sensitive_and_default_worlds_are_not() -> None:
    """The issue's bar, >= half (here 70% vs default 2.5%; 80 scenes of seed 5: 74%)."""
    known = generated_coupling_share(SEED, 40, "known_truth")
    default = generated_coupling_share(SEED, 40, "default")
    assert known.share >= 0.5
    assert default.share < 0.25 and known.share - default.share > 0.3


def test_written_worlds_give_the_generated_share(tmp_path: Path) -> None:
    roots = [tmp_path / f"c{c}" for c in (0, 1)]
    for root, coupling in zip(roots, (0.0, 1.0), strict=True):
        write_synthetic_world(root, 0, 6, SEED, coupling=coupling, progress=False, profile="known_truth")
    written = coupling_sensitive_share(roots[0], roots[1])
    assert written == generated_coupling_share(SEED, 6, "known_truth")
    assert written.n_scenarios == 6 and written.n_sensitive > 0
    with pytest.raises(ValueError, match="profile"):
        generated_coupling_share(SEED, 1, "no-such-profile")


def _p_gives_way(tables: Tables, s_m: np.ndarray, v_mps: np.ndarray, partner: int) -> float:
    """P(partner gives way to the AV) from the arrival times at t = 49 (the rule in `decisions`)."""
    t_av = (tables.conflict_s_m[0, partner] - s_m[0]) / max(v_mps[0], 1.0)
    t_partner = (tables.conflict_s_m[partner, 0] - s_m[partner]) / max(v_mps[partner], 1.0)
    return 0.5 * (1.0 + erf((t_partner - t_av) / (2.0 * ARRIVAL_NOISE_S)))


def _open_partners(snap: cont.Snapshot) -> list[int]:
    """AV partners within the reader's radius whose choice is uncommitted at t = 49 and far from 0/1."""
    tb, s, v = snap.tables, snap.state.s_m[0], snap.state.v_mps[0]
    xy49 = tb.paths_m[np.arange(tb.n), (s / 0.5).astype(int)]
    near = np.hypot(*(xy49 - xy49[0]).T) <= ACTOR_RADIUS_M
    return [
        int(tb.ci[p])
        for p in np.flatnonzero(tb.c_av & ~snap.committed[0])
        if near[tb.ci[p]] and 0.2 <= _p_gives_way(tb, s, v, int(tb.ci[p])) <= 0.8
    ]


def test_known_truth_scenes_hold_an_open_interaction_and_keep_their_timing() -> None:
    """Most scenes hold an open partner and a steady AV; all three route/junction kinds occur."""
    n, opened, steady, single, far, near = 40, 0, 0, 0, 0, 0
    for index in range(n):
        rng, _ = scenario_streams(SEED, "val", index)
        scene = compose_scene(rng, "known_truth")
        snap = cont.run_history(list(scene.plans), scene.network, 1.0, rng)
        opened += bool(_open_partners(snap))
        steady += abs(snap.history_v_mps[0, -1] - snap.history_v_mps[0, 0]) < 0.1
        av, lanes = scene.plans[0], scene.network.lane_by_id
        k = next(k for k, lane in enumerate(av.lane_ids) if lanes[lane].is_intersection)
        ahead_m = av.lane_offsets_m[k] - snap.state.s_m[0, 0]
        far, near = far + (ahead_m > 50.0), near + (ahead_m <= 50.0)
        single += len(lanes[av.lane_ids[k - 1]].successors) == 1  # one way on: a single-route scene
        assert scene.layout in ("four_way", "t_junction") and scene.variant == "conflict"
    assert opened >= 0.9 * n and steady >= 0.9 * n
    assert far > 0 and near > 0 and single > 0  # intersection, other and single-route strata occur


def test_coupling_makes_progress_depend_not_the_drawn_marginals() -> None:
    """Over free continuations: at coupling 1 the AV's and a partner's progress are anti-correlated."""
    n_draws = 200
    corr: dict[float, list[float]] = {0.0: [], 1.0: []}
    for index in range(8):
        rng, _ = scenario_streams(SEED, "val", index)
        scene = compose_scene(rng, "known_truth")
        snap = cont.run_history(list(scene.plans), scene.network, 1.0, rng)
        partners = _open_partners(snap)
        drawn = {}
        for coupling in corr:
            choices = cont.future_decisions(snap, coupling, np.random.default_rng(index), n_draws)
            s_m, _ = cont.run_future(snap, choices)
            drawn[coupling] = dec.av_choices(snap.tables, choices)
            progress = s_m[:, :, -1] - snap.state.s_m[0][None, :]
            for partner in partners:
                if progress[:, partner].std() > 0.1 and progress[:, 0].std() > 0.1:
                    corr[coupling].append(float(np.corrcoef(progress[:, 0], progress[:, partner])[0, 1]))
        for partner in partners:  # same noise draws: the drawn choices agree, coupling only answers them
            assert np.array_equal(drawn[0.0].av_goes[:, partner], drawn[1.0].av_goes[:, partner])
            p0 = drawn[0.0].yields_to_av[:, partner].mean()
            p1 = drawn[1.0].yields_to_av[:, partner].mean()
            pooled = 0.5 * (p0 + p1)
            assert abs(p0 - p1) < 4.0 * np.sqrt(pooled * (1 - pooled) * 2 / n_draws) + 1e-9
    assert len(corr[1.0]) >= 5
    assert np.mean(corr[1.0]) < -0.3 < np.mean(corr[0.0])
    assert abs(np.mean(corr[0.0])) < 0.15


def test_known_truth_windows_are_short_and_nothing_follows_the_av() -> None:
    """Plans carry the profile's window (default 5 s), and the gates open by it; no vehicle tails the AV."""
    for index in range(12):
        rng, _ = scenario_streams(SEED, "val", index)
        default = compose_scene(rng, "default")
        assert {p.lookahead_s for p in default.plans} == {LOOKAHEAD_S}
        rng, _ = scenario_streams(SEED, "val", index)
        scene = compose_scene(rng, "known_truth")
        assert {p.lookahead_s for p in scene.plans} == {KNOWN_TRUTH_LOOKAHEAD_S}
        snap = cont.run_history(list(scene.plans), scene.network, 1.0, rng)
        tb, s, v = snap.tables, snap.state.s_m, snap.state.v_mps
        # an independent reading of the gate: cj within v * window + 8 m of the conflict, not cleared
        dist = tb.c_conflict_j_m - s[0, tb.cj]
        expected = (dist < v[0, tb.cj] * KNOWN_TRUTH_LOOKAHEAD_S + 8.0) & (s[0, tb.cj] < tb.c_clear_m)
        assert np.array_equal(dynamics.gates(tb, s, v)[0], expected)
        # whatever follows the AV at t = 49 cannot reach its position there within the 6 s horizon
        for j in np.flatnonzero(tb.fj == 0):
            i = int(tb.fi[j])
            on_shared = tb.f_from_m[j] <= min(s[0, i] - tb.f_offset_m[j], s[0, 0]) <= tb.f_to_m[j]
            behind_m = s[0, 0] + tb.f_offset_m[j] - s[0, i] - tb.f_len_m[j]  # in i's arc length
            if on_shared and behind_m > 0.0 and not tb.held[i]:
                assert behind_m > tb.desired_mps[i] * N_FUTURE_STEPS * STEP_S, (index, scene.plans[i].kind)
