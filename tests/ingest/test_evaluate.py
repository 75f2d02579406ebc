"""The evaluation worker on the real AV2 scenario: planner records -> Arrow -> a warehouse that checks out.

Forecasts are built by hand (constant velocity with speed and lateral variations per mode), so this
exercises real map geometry, routes and recorded futures without training a model.
"""

from __future__ import annotations

import numpy as np
import pytest

from ingest import arrow_records
from ingest.evaluate import ScenarioTask, run_fact_shard, scenario_dimension_shard
from ingest.forecast_sources import FORECASTER_FACTS
from ingest.study_design import write_study_design
from planner.candidates import generate_candidates
from planner.config import PlannerConfig
from planner.settings import study_settings
from planner.support import candidate_min_distance_m
from records.forecast import JointForecast, MarginalForecast
from records.scenario import CURRENT_STEP, N_FUTURE_STEPS, STEP_S, Scenario
from scenarios.strata import classify_stratum
from sql import load_sql
from warehouse.catalogue import RUN_FACTS, SCENARIO_DIMENSIONS
from warehouse.connection import connect
from warehouse.writers import write_dimension, write_shard

SPEED_FACTORS = (1.0, 0.0, 0.5, 1.0, 1.5, 2.0)  # mode 0 is exact constant velocity
LATERAL_M = (0.0, 0.0, 0.5, -0.5, 1.0, -1.0)


def _mode_paths(scenario: Scenario) -> np.ndarray:
    """(M, N, 60, 2): each agent's constant-velocity path, sped up / slowed and shifted sideways per mode."""
    xy = scenario.history_xy_m[:, CURRENT_STEP]
    v = scenario.history_velocity_mps[:, CURRENT_STEP]
    t = STEP_S * np.arange(1, N_FUTURE_STEPS + 1)
    speed = np.linalg.norm(v, axis=-1, keepdims=True)
    normal = np.where(speed > 0.1, np.stack([-v[:, 1], v[:, 0]], axis=-1) / np.maximum(speed, 1e-9), 0.0)
    paths = []
    for factor, lateral in zip(SPEED_FACTORS, LATERAL_M, strict=True):
        ramp = np.minimum(t / 3.0, 1.0)[None, :, None]
        paths.append(xy[:, None] + factor * v[:, None] * t[None, :, None] + lateral * ramp * normal[:, None])
    return np.stack(paths)


def hand_forecasts(scenario: Scenario) -> tuple[JointForecast, MarginalForecast]:
    """A joint forecast with distinct AV modes and its marginal counterpart (same paths per actor)."""
    paths = _mode_paths(scenario)
    probs = np.array([0.1, 0.1, 0.2, 0.2, 0.25, 0.15])
    joint = JointForecast(av_xy_m=paths[:, 0], traffic_xy_m=paths[:, 1:], probs=probs)
    traffic = np.moveaxis(paths[:, 1:], 0, 1)  # (A, M, 60, 2)
    marginal = MarginalForecast(
        av_xy_m=paths[:, 0],
        av_probs=probs,
        traffic_xy_m=traffic,
        traffic_probs=np.broadcast_to(probs, (scenario.n_traffic, 6)).copy(),
    )
    return joint, marginal


def route_splitting_threshold(scenario: Scenario, joint: JointForecast, config: PlannerConfig) -> float:
    """A support threshold between the routes' own statistics, so some routes fall back and some do not.

    A route falls back when one of its candidates is farther than the threshold from every AV mode,
    i.e. when the route's largest min-over-modes distance exceeds it.
    """
    candidates = generate_candidates(scenario, config)
    distance = candidate_min_distance_m(candidates, joint)
    per_route = [distance[candidates.route_index == r].max() for r in np.unique(candidates.route_index)]
    assert max(per_route) > min(per_route), "the real scenario's routes need different support statistics"
    return float(min(per_route) + max(per_route)) / 2


@pytest.fixture()
def real_warehouse(real_scenario: Scenario):
    config = PlannerConfig()
    stratum = classify_stratum(real_scenario).value
    joint, marginal = hand_forecasts(real_scenario)
    task = ScenarioTask(real_scenario, "evaluation", stratum, "shared/av2", joint, marginal)
    dims = scenario_dimension_shard([task], config)
    assert dims.failures == ()
    threshold = route_splitting_threshold(real_scenario, joint, config)
    settings = study_settings()
    facts = run_fact_shard("real-run", [task], threshold, settings, config)
    assert facts.failures == ()
    con = connect(":memory:")
    write_study_design(con, settings, config)
    assert set(dims.tables) == set(SCENARIO_DIMENSIONS)  # the worker makes every table the driver writes
    assert set(facts.tables) == set(RUN_FACTS) - set(FORECASTER_FACTS)  # those the forecaster brings
    for name in SCENARIO_DIMENSIONS:
        write_dimension(con, name, dims.tables[name])
    write_dimension(
        con,
        "runs",
        arrow_records.run_row(
            run_id="real-run",
            train_size=1,
            seed=0,
            source="trained",
            joint_checkpoint="",
            marginal_checkpoint="",
            support_threshold_m=threshold,
            n_params_joint=1,
            n_params_marginal=1,
            config_json="{}",
        ),
    )
    assert write_shard(con, "real-run", "eval-00000", facts.tables)
    yield con
    con.close()


def test_real_scenario_records_pass_the_warehouse_checks(real_warehouse) -> None:
    """The stored decisions equal the costs re-derived in SQL, on fallback routes as on the others."""
    con = real_warehouse
    fallback = [r[0] for r in con.execute("select fallback from route_support").fetchall()]
    assert any(fallback) and not all(fallback)
    assert con.execute(load_sql("queries/check_shared_support.sql")).fetchall() == []
    costs = con.execute(load_sql("queries/check_decision_costs.sql"), {"tolerance": 1e-9}).fetchall()
    assert costs == []
    n_routes = con.execute("select count(*) from routes").fetchall()[0][0]
    n_contrasts = con.execute(
        "select count(*) from route_contrasts where setting_id = 'tau1-lam1-fp1-h6'"
    ).fetchall()[0][0]
    assert n_routes >= 1 and n_contrasts == n_routes


def test_real_scenario_control_differs_and_lambda_zero_does_not(real_warehouse) -> None:
    con = real_warehouse
    rows = dict(con.execute(
        "select setting_id, bool_or(cost_changed) from route_contrasts "
        "where setting_id in ('tau1-lam0-fp1-h6', 'tau1-lam1-fp1-h6') group by 1"
    ).fetchall())  # fmt: skip
    assert rows == {"tau1-lam0-fp1-h6": False, "tau1-lam1-fp1-h6": True}
    neff = con.execute(
        "select avg(neff_joint), avg(neff_control) from candidate_concentration "
        "where setting_id = 'tau1-lam1-fp1-h6'"
    ).fetchall()[0]
    assert 1.0 <= neff[0] <= 6.0 and 1.0 <= neff[1] <= 6.0
