"""Reactive outcomes scoring.

The recorded future as reactive traffic reproduces the recorded outcomes exactly; only boxes that
exist can collide; regret >= 0 with a zero on every route; readings per candidate.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.candidates import generate_candidates
from planner.config import PlannerConfig
from planner.outcomes import score_recorded_outcomes_by_reading
from planner.reactive_outcomes import score_reactive_outcomes_by_reading
from records.reactive import ReactiveTraffic
from records.scenario import ActorType
from scenarios.strata import Stratum
from tests.support.scenes import make_scene

from .factories import make_scenario

CONFIG = PlannerConfig()


def recorded_as_reactive(scenario, n_candidates: int) -> ReactiveTraffic:
    """The recorded future broadcast to every candidate, valid where it was recorded."""
    shape = (n_candidates, scenario.n_traffic, scenario.future_valid.shape[1])
    return ReactiveTraffic(
        "idm_log_replay",
        np.broadcast_to(scenario.future_xy_m[1:], (*shape, 2)).copy(),
        np.broadcast_to(scenario.future_heading_rad[1:], shape).copy(),
        np.broadcast_to(scenario.future_valid[1:], shape).copy(),
    )


@pytest.mark.parametrize(
    ("stratum", "seed"),
    [
        (Stratum.CONVERGING_INTERSECTION_MULTI_ROUTE, 1),
        (Stratum.CONVERGING_SINGLE_ROUTE, 2),
        (Stratum.NONCONVERGING_OTHER_MULTI_ROUTE, 3),
    ],
)
def test_recorded_future_as_reactive_traffic_gives_the_recorded_outcomes_exactly(stratum, seed):
    scenario = make_scene(f"s{seed}", stratum, seed).scenario
    cands = generate_candidates(scenario, CONFIG)
    recorded = score_recorded_outcomes_by_reading(scenario, cands, CONFIG)
    reactive = score_reactive_outcomes_by_reading(
        scenario, cands, recorded_as_reactive(scenario, len(cands.candidate_ids)), CONFIG
    )
    assert len(recorded) == len(reactive) == 2
    for rec, rea in zip(recorded, reactive, strict=True):
        assert rea.clearance_reading == rec.clearance_reading and rea.rule == "idm_log_replay"
        for name in ("overlap", "clearance_cost", "cost", "regret"):
            np.testing.assert_array_equal(getattr(rea, name), getattr(rec, name), err_msg=name)
    assert recorded[0].clearance_cost.any()  # the scenes have nearby traffic: the identity is not vacuous


def leader_scenario():
    # A stopped car 30 m ahead in the AV's lane, recorded for the whole future.
    return make_scenario(8.0, actors=[((30.0, 0.0), (0.0, 0.0), ActorType.VEHICLE)])


def test_only_boxes_that_exist_collide_and_each_candidate_sees_its_own_traffic():
    scenario = leader_scenario()
    cands = generate_candidates(scenario, CONFIG)
    n = len(cands.candidate_ids)
    fast = cands.candidate_ids.index("r0/a+2/l+0")
    base = recorded_as_reactive(scenario, n)
    (rec_all, _) = score_recorded_outcomes_by_reading(scenario, cands, CONFIG)
    assert rec_all.overlap[1, 2, fast]  # unit footprint, 6 s: the fast candidate reaches the car
    valid = base.valid.copy()
    valid[fast] = False  # the car does not exist for the fast candidate only
    gone = ReactiveTraffic(base.rule, base.xy_m, base.heading_rad, valid)
    out, observed = score_reactive_outcomes_by_reading(scenario, cands, gone, CONFIG)
    assert not out.overlap[:, :, fast].any()
    assert out.clearance_cost[:, :, fast].max() == 0.0
    assert observed.clearance_cost[:, :, fast].max() == 0.0  # no observed step: the term is 0
    others = np.arange(n) != fast
    np.testing.assert_array_equal(out.overlap[:, :, others], rec_all.overlap[:, :, others])
    # The car moved out of the lane for the fast candidate only: that candidate alone changes.
    xy = base.xy_m.copy()
    xy[fast, :, :, 1] += 40.0
    moved = score_reactive_outcomes_by_reading(
        scenario, cands, ReactiveTraffic(base.rule, xy, base.heading_rad, base.valid), CONFIG
    )[0]
    assert not moved.overlap[:, :, fast].any()
    np.testing.assert_array_equal(moved.cost[:, :, others], rec_all.cost[:, :, others])


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), shift_m=st.floats(-6.0, 6.0), drop=st.floats(0.0, 1.0))
def test_reactive_regret_is_nonnegative_and_zero_at_each_routes_best(seed, shift_m, drop):
    scenario = make_scene("h", Stratum.CONVERGING_SINGLE_ROUTE, 7).scenario
    cands = generate_candidates(scenario, CONFIG)
    rng = np.random.default_rng(seed)
    base = recorded_as_reactive(scenario, len(cands.candidate_ids))
    xy = base.xy_m + shift_m * rng.random(base.xy_m.shape[:3] + (1,))
    valid = base.valid & (rng.random(base.valid.shape) >= drop)
    for out in score_reactive_outcomes_by_reading(
        scenario, cands, ReactiveTraffic(base.rule, xy, base.heading_rad, valid), CONFIG
    ):
        assert (out.regret >= 0).all()
        for r in np.unique(cands.route_index):
            assert np.allclose(out.regret[..., cands.route_index == r].min(axis=-1), 0.0)
        assert np.isfinite(out.cost).all()


def test_reactive_traffic_of_another_shape_is_refused():
    scenario = leader_scenario()
    cands = generate_candidates(scenario, CONFIG)
    wrong = recorded_as_reactive(scenario, len(cands.candidate_ids) + 1)
    with pytest.raises(ValueError, match="does not match"):
        score_reactive_outcomes_by_reading(scenario, cands, wrong, CONFIG)
