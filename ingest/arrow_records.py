"""Planner, forecast and scenario records -> Arrow tables with exactly the warehouse's columns.

Pure conversions, vectorized with numpy: the only Python loops run over routes, settings or map
elements (tens), never over fact rows. Scenario-level tables (`scenario_tables`) are shared by every
run; `run_fact_tables` holds what depends on the run's forecast. `concat_tables` stacks the tables
of many scenarios into one shard for `warehouse.writers.write_shard`.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import fields
from typing import Protocol

import numpy as np
import pyarrow as pa

from planner.config import PlannerConfig
from planner.settings import Setting, SettingFlags, setting_flags
from records.arrays import NDArrayFloat
from records.choices import ARMS, MODEL_KINDS, DataSource, ModelKind, RunSource, SplitRole
from records.decisions import CandidateSet, ReactiveOutcomes, RecordedOutcomes, RunScores, SettingDecisions
from records.forecast import N_MODES, JointForecast
from records.reactive import ReactiveTraffic
from records.scenario import AV_TRACK_ID, CURRENT_STEP, Scenario
from scenarios.description import describe_scenario

# Viewer paths: t = 0 (last observed step) then the future at 1 Hz (steps 10, 20, ..., 60).
PATH_FUTURE_STEPS = np.arange(9, 60, 10)
PATH_POINTS = 1 + PATH_FUTURE_STEPS.size
# Traffic paths (recorded and reactive): t = 0 then 2 Hz (steps 5, 10, ..., 60), boxes that exist only.
TRAFFIC_PATH_STEPS = np.arange(4, 60, 5)
# A reactive actor deviates from its recorded future when it is this far from it at some step
# (or has a box at other steps); only deviating actors get `reactive_traffic_paths` rows.
REACTIVE_PATH_TOLERANCE_M = 0.1


class ForecastMetrics(Protocol):
    """Any per-scenario metrics record with these fields (e.g. models' metric result, a frozen dataclass).

    Read-only properties, so a frozen record satisfies it (a plain attribute would ask it to be settable).
    """

    @property
    def top1_ade_m(self) -> float:
        """Top-1 ADE (m): the most probable mode's."""

    @property
    def min_ade_m(self) -> float:
        """The lowest ADE over the modes (minADE, m)."""

    @property
    def miss_rate(self) -> float:
        """Share of agents whose top-1 endpoint misses by more than 2 m."""

    @property
    def diversity_m(self) -> float:
        """Probability-weighted RMS spread of the mode endpoints (m)."""

    @property
    def separated_modes(self) -> float:
        """Modes whose endpoints lie at least 2 m apart (greedy count)."""


def _strings(values: Iterable[str] | np.ndarray) -> pa.Array:
    return pa.array(np.asarray(values, dtype=object), type=pa.string())


def _repeat(value: str, n: int) -> pa.Array:
    return pa.array([value] * n, type=pa.string())


def _floats(values: np.ndarray) -> pa.Array:
    return pa.array(np.ascontiguousarray(values, dtype=np.float64).ravel(), type=pa.float64())


def _ints(values: np.ndarray) -> pa.Array:
    return pa.array(np.ascontiguousarray(values, dtype=np.int32).ravel(), type=pa.int32())


def _bools(values: np.ndarray) -> pa.Array:
    return pa.array(np.ascontiguousarray(values, dtype=bool).ravel(), type=pa.bool_())


def flat_paths(xy_m: NDArrayFloat) -> pa.Array:
    """(K, P, 2) point sequences -> K float32 lists x0, y0, x1, y1, ... (the warehouse's FLOAT[])."""
    k, p = xy_m.shape[:2]
    values = pa.array(np.ascontiguousarray(xy_m, dtype=np.float32).ravel(), type=pa.float32())
    offsets = pa.array(np.arange(k + 1, dtype=np.int32) * (2 * p), type=pa.int32())
    return pa.ListArray.from_arrays(offsets, values)


def _ragged_paths(polylines: Sequence[NDArrayFloat]) -> pa.Array:
    """Polylines of different lengths (each (P_i, 2)) -> float32 lists."""
    lengths = np.array([2 * len(p) for p in polylines], dtype=np.int32)
    offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int32)
    flat = (
        np.concatenate([np.asarray(p, dtype=np.float32).ravel() for p in polylines])
        if polylines
        else np.zeros(0, dtype=np.float32)
    )
    return pa.ListArray.from_arrays(pa.array(offsets, type=pa.int32()), pa.array(flat, type=pa.float32()))


def route_ids_of_candidates(scenario: Scenario, candidates: CandidateSet) -> np.ndarray:
    """(C,) route_id of every candidate, from its route index."""
    route_ids = np.array([r.route_id for r in scenario.routes] + [""], dtype=object)
    index = np.asarray(candidates.route_index)
    if index.size and (index.min() < 0 or index.max() >= len(scenario.routes)):
        raise ValueError(
            f"scenario {scenario.scenario_id}: candidate route_index outside 0..{len(scenario.routes) - 1}"
        )
    return route_ids[index]


# --- dimensions -------------------------------------------------------------------------------


SETTING_FLAG_COLUMNS = tuple(f.name for f in fields(SettingFlags))


def setting_rows(settings: Iterable[Setting]) -> pa.Table:
    """`settings` rows with their study-design flags, e.g. from `planner.settings.study_settings()`."""
    items = tuple(settings)
    flags = [setting_flags(s) for s in items]
    return pa.table(
        {
            "setting_id": _strings([s.setting_id for s in items]),
            "tau_m": _floats(np.array([s.tau_m for s in items])),
            "coupling_lambda": _floats(np.array([s.coupling_lambda for s in items])),
            "footprint_scale": _floats(np.array([s.footprint_scale for s in items])),
            "horizon_s": _floats(np.array([s.horizon_s for s in items])),
            "kind": _strings([getattr(s.kind, "value", s.kind) for s in items]),
            **{name: _bools(np.array([getattr(f, name) for f in flags])) for name in SETTING_FLAG_COLUMNS},
        }
    )


def planner_config_row(config: PlannerConfig) -> pa.Table:
    """The one `planner_config` row: the cost weights and constants the views read, and the whole config."""
    values = config.design_values()
    return pa.table(
        {
            "config_id": pa.array([1], pa.int32()),
            **{
                name: pa.array([float(values[name])], pa.float64())
                for name in (
                    "collision_weight",
                    "clearance_weight",
                    "progress_weight",
                    "comfort_weight",
                    "clearance_margin_m",
                    "progress_scale_m",
                    "support_coverage",
                )
            },
            "clearance_reading": pa.array([values["clearance_reading"]], pa.string()),
            "config_json": pa.array([json.dumps(values, sort_keys=True)], pa.string()),
        }
    )


def run_data_source_row(run_id: str, data_source: DataSource) -> pa.Table:
    """The one `run_data_sources` row: where the run's scenarios came from."""
    return pa.table(
        {"run_id": pa.array([run_id], pa.string()), "data_source": pa.array([data_source], pa.string())}
    )


def run_row(
    run_id: str,
    train_size: int,
    seed: int,
    support_threshold_m: float,
    *,
    source: RunSource = "trained",
    joint_checkpoint: str | None = None,
    marginal_checkpoint: str | None = None,
    n_params_joint: int | None = None,
    n_params_marginal: int | None = None,
    config_json: str | None = None,
) -> pa.Table:
    """The one `runs` row of a run."""
    return pa.table(
        {
            "run_id": pa.array([run_id], pa.string()),
            "train_size": pa.array([train_size], pa.int32()),
            "seed": pa.array([seed], pa.int32()),
            "source": pa.array([source], pa.string()),
            "joint_checkpoint": pa.array([joint_checkpoint], pa.string()),
            "marginal_checkpoint": pa.array([marginal_checkpoint], pa.string()),
            "support_threshold_m": pa.array([support_threshold_m], pa.float64()),
            "n_params_joint": pa.array([n_params_joint], pa.int32()),
            "n_params_marginal": pa.array([n_params_marginal], pa.int32()),
            "config_json": pa.array([config_json], pa.string()),
        }
    )


def scenario_rows(
    scenario: Scenario, split_role: SplitRole, stratum: str, source_path: str | None
) -> pa.Table:
    """The one `scenarios` row of a scenario."""
    return pa.table(
        {
            "scenario_id": pa.array([scenario.scenario_id], pa.string()),
            "split_role": pa.array([split_role], pa.string()),
            "stratum": pa.array([stratum], pa.string()),
            "city": pa.array([scenario.city], pa.string()),
            "n_traffic": pa.array([scenario.n_traffic], pa.int32()),
            "n_routes": pa.array([len(scenario.routes)], pa.int32()),
            "future_availability": pa.array([scenario.future_availability], pa.float64()),
            "source_path": pa.array([None if source_path is None else str(source_path)], pa.string()),
            **scenario_description_columns(scenario),
        }
    )


def scenario_description_columns(scenario: Scenario) -> dict[str, pa.Array]:
    """The `scenarios` columns of the paper's study description (`scenarios.description`)."""
    described = describe_scenario(scenario)
    return {
        "traffic_future_complete": pa.array([described.traffic_future_complete], pa.bool_()),
        "nearest_traffic_distance_m": pa.array([described.nearest_traffic_distance_m], pa.float64()),
    }


def route_rows(scenario: Scenario, candidates: CandidateSet) -> pa.Table:
    """`routes` rows: every route of the scenario with its candidate count."""
    n_routes = len(scenario.routes)
    counts = np.bincount(np.asarray(candidates.route_index, dtype=np.int64), minlength=n_routes)
    return pa.table(
        {
            "scenario_id": _repeat(scenario.scenario_id, n_routes),
            "route_id": _strings([r.route_id for r in scenario.routes]),
            "route_index": _ints(np.arange(n_routes)),
            "length_m": _floats(np.array([r.length_m for r in scenario.routes], dtype=np.float64)),
            "n_candidates": _ints(counts[:n_routes]),
        }
    )


def candidate_rows(scenario: Scenario, candidates: CandidateSet) -> pa.Table:
    """`candidates` rows, one per candidate of the scenario."""
    n = len(candidates.candidate_ids)
    return pa.table(
        {
            "scenario_id": _repeat(scenario.scenario_id, n),
            "candidate_id": _strings(candidates.candidate_ids),
            "route_id": _strings(route_ids_of_candidates(scenario, candidates)),
            "candidate_index": _ints(np.arange(n)),
            "accel_target_mps2": _floats(candidates.accel_target_mps2),
            "lateral_offset_m": _floats(candidates.lateral_offset_m),
            "progress_m": _floats(candidates.progress_m),
            "progress_cost": _floats(candidates.progress_cost),
            "comfort_cost": _floats(candidates.comfort_cost),
        }
    )


def recorded_outcome_rows(
    scenario: Scenario, candidates: CandidateSet, outcomes: RecordedOutcomes | ReactiveOutcomes
) -> pa.Table:
    """`recorded_outcomes` rows: the (S, H, C) outcome arrays flattened, candidate fastest.

    Reactive outcomes hold the same arrays and keys (`reactive_outcome_rows` adds their rule).
    """
    s, h, c = np.shape(outcomes.cost)
    ids = np.asarray(candidates.candidate_ids, dtype=object)
    return pa.table(
        {
            "scenario_id": _repeat(scenario.scenario_id, s * h * c),
            "candidate_id": _strings(np.tile(ids, s * h)),
            "footprint_scale": _floats(np.repeat(np.asarray(outcomes.footprint_scales), h * c)),
            "horizon_s": _floats(np.tile(np.repeat(np.asarray(outcomes.horizons_s), c), s)),
            "clearance_reading": _repeat(outcomes.clearance_reading, s * h * c),
            "overlap": _bools(outcomes.overlap),
            "clearance_cost": _floats(outcomes.clearance_cost),
            "cost": _floats(outcomes.cost),
            "regret": _floats(np.maximum(np.asarray(outcomes.regret, dtype=np.float64), 0.0)),
        }
    )


def reactive_outcome_rows(
    scenario: Scenario, candidates: CandidateSet, outcomes: ReactiveOutcomes
) -> pa.Table:
    """`reactive_outcomes` rows: the recorded-outcome columns of the reactive arrays, plus the rule."""
    rows = recorded_outcome_rows(scenario, candidates, outcomes)  # the same (S, H, C) arrays and keys
    return rows.add_column(
        rows.schema.get_field_index("clearance_reading") + 1, "rule", _repeat(outcomes.rule, rows.num_rows)
    )


def _traffic_paths(
    start_xy_m: NDArrayFloat, start_valid: np.ndarray, future_xy_m: NDArrayFloat, valid: np.ndarray
) -> pa.Array:
    """(K, 2) starts, (K, 60, 2) futures and their validity -> K float32 point lists of the boxes that exist.

    Points at t = 0 (the last observed step) and 2 Hz to 6 s; a step without a box has no point, so a
    track that starts late or ends early has fewer points.
    """
    xy = np.concatenate([start_xy_m[:, None], future_xy_m[:, TRAFFIC_PATH_STEPS]], axis=1)  # (K, 13, 2)
    exists = np.concatenate([start_valid[:, None], valid[:, TRAFFIC_PATH_STEPS]], axis=1)  # (K, 13)
    counts = exists.sum(axis=1).astype(np.int32)
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
    points = pa.array(np.ascontiguousarray(xy[exists], dtype=np.float32).ravel(), type=pa.float32())
    return pa.ListArray.from_arrays(pa.array(2 * offsets, type=pa.int32()), points)


def recorded_traffic_path_rows(scenario: Scenario) -> pa.Table:
    """`recorded_traffic_paths` rows: every traffic actor's recorded future, t = 0..6 s at 2 Hz."""
    n = scenario.n_traffic
    xy = _traffic_paths(
        scenario.history_xy_m[1:, CURRENT_STEP],
        scenario.history_valid[1:, CURRENT_STEP],
        scenario.future_xy_m[1:],
        scenario.future_valid[1:],
    )
    return pa.table(
        {
            "scenario_id": _repeat(scenario.scenario_id, n),
            "track_id": _strings(scenario.track_ids[1:]),
            "xy_m": xy,
        }
    )


def deviating_actors(scenario: Scenario, traffic: ReactiveTraffic) -> np.ndarray:
    """(C, A) whether each candidate's reactive actor leaves its recorded future (the viewer's rows)."""
    recorded_valid = np.asarray(scenario.future_valid[1:], dtype=bool)[None]  # (1, A, F)
    valid = np.asarray(traffic.valid, dtype=bool)
    both = valid & recorded_valid
    gap = np.linalg.norm(np.asarray(traffic.xy_m) - np.asarray(scenario.future_xy_m[1:])[None], axis=-1)
    far = np.where(both, gap, 0.0).max(axis=-1, initial=0.0) > REACTIVE_PATH_TOLERANCE_M
    deviating: np.ndarray = far | (valid != recorded_valid).any(axis=-1)
    return deviating


def reactive_traffic_path_rows(
    scenario: Scenario, candidates: CandidateSet, traffic: ReactiveTraffic
) -> pa.Table:
    """`reactive_traffic_paths` rows: each candidate's deviating reactive actors, t = 0..6 s at 2 Hz."""
    c, a = np.nonzero(deviating_actors(scenario, traffic))
    xy = _traffic_paths(
        scenario.history_xy_m[1:, CURRENT_STEP][a],
        scenario.history_valid[1:, CURRENT_STEP][a],
        np.asarray(traffic.xy_m)[c, a],
        np.asarray(traffic.valid)[c, a],
    )
    return pa.table(
        {
            "scenario_id": _repeat(scenario.scenario_id, c.size),
            "candidate_id": _strings(np.asarray(candidates.candidate_ids, dtype=object)[c]),
            "track_id": _strings(np.asarray(scenario.track_ids[1:], dtype=object)[a]),
            "xy_m": xy,
        }
    )


def map_geometry_rows(scenario: Scenario) -> pa.Table:
    """`map_geometry` rows: lane centerlines and boundaries, crosswalks and drivable areas."""
    ids: list[str] = []
    kinds: list[str] = []
    polylines: list[NDArrayFloat] = []
    for lane in scenario.map.lanes:
        for suffix, kind, xy in (
            ("centerline", "lane_centerline", lane.centerline_m),
            ("left", "lane_boundary", lane.left_boundary_m),
            ("right", "lane_boundary", lane.right_boundary_m),
        ):
            ids.append(f"lane{lane.lane_id}/{suffix}")
            kinds.append(kind)
            polylines.append(xy)
    for k, polygon in enumerate(scenario.map.crosswalks_m):
        ids.append(f"crosswalk{k}")
        kinds.append("crosswalk")
        polylines.append(polygon)
    for k, polygon in enumerate(scenario.map.drivable_areas_m):
        ids.append(f"drivable{k}")
        kinds.append("drivable_area")
        polylines.append(polygon)
    return pa.table(
        {
            "scenario_id": _repeat(scenario.scenario_id, len(ids)),
            "element_id": _strings(ids),
            "kind": _strings(kinds),
            "xy_m": _ragged_paths(polylines),
        }
    )


def _path_points(start_xy_m: NDArrayFloat, future_xy_m: NDArrayFloat) -> NDArrayFloat:
    """(..., 2) start and (..., 60, 2) futures -> (..., 7, 2): t = 0 then 1 Hz to 6 s."""
    return np.concatenate([start_xy_m[..., None, :], future_xy_m[..., PATH_FUTURE_STEPS, :]], axis=-2)


def candidate_path_rows(scenario: Scenario, candidates: CandidateSet) -> pa.Table:
    """`candidate_paths` rows: each candidate at t = 0..6 s, 1 Hz."""
    n = len(candidates.candidate_ids)
    start = np.broadcast_to(scenario.history_xy_m[0, CURRENT_STEP], (n, 2))
    points = _path_points(start, np.asarray(candidates.xy_m))
    return pa.table(
        {
            "scenario_id": _repeat(scenario.scenario_id, n),
            "candidate_id": _strings(candidates.candidate_ids),
            "xy_m": flat_paths(points),
        }
    )


def scenario_tables(
    scenario: Scenario,
    candidates: CandidateSet,
    outcomes: RecordedOutcomes,
    *,
    split_role: SplitRole,
    stratum: str,
    source_path: str | None,
) -> dict[str, pa.Table]:
    """Every scenario-level table of one scenario (shared by all runs), keyed by warehouse table."""
    return {
        "scenarios": scenario_rows(scenario, split_role, stratum, source_path),
        "routes": route_rows(scenario, candidates),
        "candidates": candidate_rows(scenario, candidates),
        "recorded_outcomes": recorded_outcome_rows(scenario, candidates, outcomes),
        "map_geometry": map_geometry_rows(scenario),
        "candidate_paths": candidate_path_rows(scenario, candidates),
    }


# --- run facts --------------------------------------------------------------------------------


def mode_prob_rows(run_id: str, scenario_id: str, joint: JointForecast) -> pa.Table:
    """`mode_probs` rows: the six scene-mode probabilities."""
    return pa.table(
        {
            "run_id": _repeat(run_id, N_MODES),
            "scenario_id": _repeat(scenario_id, N_MODES),
            "mode": _ints(np.arange(N_MODES)),
            "p": _floats(joint.probs),
        }
    )


def forecast_path_rows(run_id: str, scenario: Scenario, joint: JointForecast) -> pa.Table:
    """`forecast_paths` rows: the AV and every traffic actor in each joint mode, t = 0..6 s at 1 Hz."""
    n_traffic = joint.traffic_xy_m.shape[1]
    if n_traffic != scenario.n_traffic:
        raise ValueError(
            f"scenario {scenario.scenario_id}: forecast has {n_traffic} traffic actors, "
            f"scenario {scenario.n_traffic}"
        )
    start = scenario.history_xy_m[:, CURRENT_STEP]  # (N, 2)
    futures = np.concatenate([np.asarray(joint.av_xy_m)[:, None], np.asarray(joint.traffic_xy_m)], axis=1)
    points = _path_points(np.broadcast_to(start, (N_MODES, *start.shape)), futures)  # (6, N, 7, 2)
    n_agents = n_traffic + 1
    track_ids = np.asarray((AV_TRACK_ID, *scenario.track_ids[1:]), dtype=object)
    return pa.table(
        {
            "run_id": _repeat(run_id, N_MODES * n_agents),
            "scenario_id": _repeat(scenario.scenario_id, N_MODES * n_agents),
            "forecast": _repeat("joint", N_MODES * n_agents),
            "mode": _ints(np.repeat(np.arange(N_MODES), n_agents)),
            "track_id": _strings(np.tile(track_ids, N_MODES)),
            "xy_m": flat_paths(points.reshape(N_MODES * n_agents, PATH_POINTS, 2)),
        }
    )


def _candidate_mode_rows(
    run_id: str, scenario_id: str, candidate_ids: np.ndarray, n_modes: int, n_scales: int
) -> dict[str, pa.Array]:
    """Key columns of a (S, C, M) fact flattened with mode fastest."""
    c = candidate_ids.size
    return {
        "run_id": _repeat(run_id, n_scales * c * n_modes),
        "scenario_id": _repeat(scenario_id, n_scales * c * n_modes),
        "candidate_id": _strings(np.tile(np.repeat(candidate_ids, n_modes), n_scales)),
        "mode": _ints(np.tile(np.arange(n_modes), n_scales * c)),
    }


def _decision_rows(
    run_id: str,
    scenario: Scenario,
    candidate_ids: np.ndarray,
    route_fallback: np.ndarray,
    decisions: SettingDecisions,
) -> tuple[pa.Table, pa.Table]:
    """`route_decisions` (T, 2, R flattened) and `route_comparisons` (T, R) rows.

    Routes without candidates (selection index < 0) have no decision and are left out.
    """
    t_count, n_arms, r_count = np.shape(decisions.selected)
    if n_arms != len(ARMS):
        raise ValueError(f"decisions hold {n_arms} arms, expected {len(ARMS)}")
    route_ids = np.asarray([r.route_id for r in scenario.routes], dtype=object)
    pre = np.asarray(decisions.preselected, dtype=np.int64)
    sel = np.asarray(decisions.selected, dtype=np.int64)
    decided = (pre >= 0) & (sel >= 0)
    t_idx, a_idx, r_idx = np.nonzero(decided)
    pre_c, sel_c = pre[decided], sel[decided]
    setting_ids = np.asarray(decisions.setting_ids, dtype=object)
    n = t_idx.size
    route_decisions = pa.table(
        {
            "run_id": _repeat(run_id, n),
            "scenario_id": _repeat(scenario.scenario_id, n),
            "route_id": _strings(route_ids[r_idx]),
            "setting_id": _strings(setting_ids[t_idx]),
            "arm": _strings(np.asarray(ARMS, dtype=object)[a_idx]),
            "preselected_candidate_id": _strings(candidate_ids[pre_c]),
            "selected_candidate_id": _strings(candidate_ids[sel_c]),
            "preselected_cost": _floats(np.asarray(decisions.candidate_cost)[t_idx, a_idx, pre_c]),
            "selected_cost": _floats(np.asarray(decisions.offline_cost)[t_idx, a_idx, sel_c]),
            "fallback": _bools(np.asarray(route_fallback, dtype=bool)[r_idx]),
        }
    )
    compared = decided.all(axis=1)  # (T, R)
    ct, cr = np.nonzero(compared)
    m = ct.size
    route_comparisons = pa.table(
        {
            "run_id": _repeat(run_id, m),
            "scenario_id": _repeat(scenario.scenario_id, m),
            "route_id": _strings(route_ids[cr]),
            "setting_id": _strings(setting_ids[ct]),
            "cost_changed": _bools(np.asarray(decisions.cost_changed)[ct, cr]),
            "rank_changed": _bools(np.asarray(decisions.rank_changed)[ct, cr]),
        }
    )
    return route_decisions, route_comparisons


def run_fact_tables(
    run_id: str,
    scenario: Scenario,
    candidates: CandidateSet,
    joint: JointForecast,
    scores: RunScores,
    decisions: SettingDecisions,
) -> dict[str, pa.Table]:
    """Every run-level fact table of one scenario-run, keyed by warehouse table name."""
    sid = scenario.scenario_id
    ids = np.asarray(candidates.candidate_ids, dtype=object)
    c = ids.size
    distances = np.asarray(scores.av_mode_distance_m, dtype=np.float64)  # (C, M)
    n_modes = distances.shape[1] if distances.ndim == 2 else N_MODES
    scales = np.asarray(scores.footprint_scales, dtype=np.float64)
    s = scales.size
    route_ids = np.asarray([r.route_id for r in scenario.routes], dtype=object)

    av_mode_distances = pa.table(
        {**_candidate_mode_rows(run_id, sid, ids, n_modes, 1), "distance_m": _floats(distances)}
    )
    candidate_support = pa.table(
        {
            "run_id": _repeat(run_id, c),
            "scenario_id": _repeat(sid, c),
            "candidate_id": _strings(ids),
            "min_distance_m": _floats(distances.min(axis=1) if c else np.zeros(0)),
            "supported": _bools(scores.supported),
        }
    )
    route_support = pa.table(
        {
            "run_id": _repeat(run_id, route_ids.size),
            "scenario_id": _repeat(sid, route_ids.size),
            "route_id": _strings(route_ids),
            "fallback": _bools(scores.route_fallback),
        }
    )
    traffic_costs = pa.table(
        {
            **_candidate_mode_rows(run_id, sid, ids, n_modes, s),
            "footprint_scale": _floats(np.repeat(scales, c * n_modes)),
            "overlap": _bools(np.asarray(scores.traffic_collision) != 0),
            "clearance_cost": _floats(scores.traffic_clearance_cost),
        }
    )
    fallback_costs = pa.table(
        {
            "run_id": _repeat(run_id, s * c),
            "scenario_id": _repeat(sid, s * c),
            "candidate_id": _strings(np.tile(ids, s)),
            "footprint_scale": _floats(np.repeat(scales, c)),
            "collision_probability": _floats(scores.fallback_collision),
            "clearance_cost": _floats(scores.fallback_clearance_cost),
        }
    )
    route_decisions, route_comparisons = _decision_rows(
        run_id, scenario, ids, scores.route_fallback, decisions
    )
    return {
        "mode_probs": mode_prob_rows(run_id, sid, joint),
        "av_mode_distances": av_mode_distances,
        "candidate_support": candidate_support,
        "route_support": route_support,
        "traffic_costs": traffic_costs,
        "fallback_costs": fallback_costs,
        "route_decisions": route_decisions,
        "route_comparisons": route_comparisons,
        "forecast_paths": forecast_path_rows(run_id, scenario, joint),
    }


def forecast_metric_rows(
    run_id: str, scenario_id: str, forecast_kind: ModelKind, metrics: ForecastMetrics
) -> pa.Table:
    """The one `forecast_metrics` row of a scenario and predictor ('joint' or 'marginal')."""
    if forecast_kind not in MODEL_KINDS:
        raise ValueError(f"forecast_kind must be 'joint' or 'marginal', got {forecast_kind!r}")
    fields = ("top1_ade_m", "min_ade_m", "miss_rate", "diversity_m", "separated_modes")
    columns: dict[str, pa.Array] = {
        "run_id": pa.array([run_id], pa.string()),
        "scenario_id": pa.array([scenario_id], pa.string()),
        "forecast": pa.array([forecast_kind], pa.string()),
    }
    for name in fields:
        value = getattr(metrics, name)
        value = None if value is None or not np.isfinite(value) else float(value)
        columns[name] = pa.array([value], pa.float64())
    return pa.table(columns)


def concat_tables(parts: Iterable[Mapping[str, pa.Table]]) -> dict[str, pa.Table]:
    """Stack per-scenario table dicts into one dict per table (one shard)."""
    grouped: dict[str, list[pa.Table]] = {}
    for part in parts:
        for name, table in part.items():
            grouped.setdefault(name, []).append(table)
    return {name: pa.concat_tables(tables) for name, tables in grouped.items()}
