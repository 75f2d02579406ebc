"""The evaluation driver's per-scenario work: planner records for one scenario, as Arrow tables.

Runs in worker processes, so it takes and returns plain data: scenarios and forecasts in, dicts of
`pyarrow.Table` out. The driver (`ingest.driver`) owns the warehouse connection and writes them.
"""

from __future__ import annotations

import traceback
from collections import defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import pyarrow as pa

from ingest import arrow_records
from models.metrics import joint_forecast_metrics, marginal_forecast_metrics
from planner.candidates import generate_candidates
from planner.config import PlannerConfig
from planner.evaluate import score_and_decide
from planner.log_replay import idm_log_replay
from planner.outcomes import score_recorded_outcomes_by_reading
from planner.reactive_outcomes import score_reactive_outcomes_by_reading
from planner.settings import FOOTPRINT_SCALES, OUTCOME_HORIZONS_S, Setting
from planner.support import candidate_min_distance_m, scenario_support_statistic
from records.choices import SplitRole
from records.decisions import CandidateSet
from records.forecast import CONSTANT_VELOCITY_MODE, JointForecast, MarginalForecast
from records.reactive import ReactiveTraffic
from records.scenario import Scenario
from scenarios.synth.rollout import SyntheticRollouts, is_synthetic_world


@dataclass(frozen=True)
class ScenarioTask:
    """One scenario's inputs for one run (forecasts absent for dimension-only work)."""

    scenario: Scenario
    split_role: SplitRole
    stratum: str
    source_path: str
    joint: JointForecast | None = None
    marginal: MarginalForecast | None = None
    data_root: str = ""  # the study data's root: a synthetic world's root picks its own reactive rule


@dataclass(frozen=True)
class ShardResult:
    """Arrow tables of the scenarios that worked and (scenario_id, stage, reason) of those that did not."""

    tables: dict[str, pa.Table]
    failures: tuple[tuple[str, str, str], ...]


def _concat(parts: dict[str, list[pa.Table]]) -> dict[str, pa.Table]:
    return {name: pa.concat_tables(tables) for name, tables in parts.items() if tables}


ReactiveRollout = Callable[[Scenario, CandidateSet], ReactiveTraffic]


def reactive_rollout(data_root: str, config: PlannerConfig) -> ReactiveRollout:
    """The reactive rule of the study data at `data_root` (`records.choices.ReactiveRule`).

    A synthetic world's root continues the world's own simulation (`scenarios.synth.rollout`);
    anything else (real AV2 data, a test's scenes) gets IDM log replay (`planner.log_replay`, with
    the planner config's box sizes).
    """
    if data_root and is_synthetic_world(Path(data_root)):
        rollouts = SyntheticRollouts(Path(data_root))
        return lambda sc, cands: rollouts.reactive_traffic(sc, cands.xy_m, cands.heading_rad)
    return lambda sc, cands: idm_log_replay(sc, cands.xy_m, cands.heading_rad, config=config)


def scenario_dimension_shard(tasks: Sequence[ScenarioTask], config: PlannerConfig) -> ShardResult:
    """Run-independent records: scenarios, routes, candidates, recorded and reactive outcomes, geometry."""
    parts: dict[str, list[pa.Table]] = defaultdict(list)
    failures = []
    rollouts: dict[str, ReactiveRollout] = {}
    for task in tasks:
        sc = task.scenario
        try:
            candidates = generate_candidates(sc, config)
            readings = score_recorded_outcomes_by_reading(  # every clearance reading is stored
                sc, candidates, config, footprint_scales=FOOTPRINT_SCALES, horizons_s=OUTCOME_HORIZONS_S
            )
            if task.data_root not in rollouts:
                rollouts[task.data_root] = reactive_rollout(task.data_root, config)
            traffic = rollouts[task.data_root](sc, candidates)
            reactive = score_reactive_outcomes_by_reading(
                sc,
                candidates,
                traffic,
                config,
                footprint_scales=FOOTPRINT_SCALES,
                horizons_s=OUTCOME_HORIZONS_S,
            )
            own = {
                "scenarios": arrow_records.scenario_rows(sc, task.split_role, task.stratum, task.source_path),
                "routes": arrow_records.route_rows(sc, candidates),
                "candidates": arrow_records.candidate_rows(sc, candidates),
                "recorded_outcomes": pa.concat_tables(
                    [arrow_records.recorded_outcome_rows(sc, candidates, o) for o in readings]
                ),
                "reactive_outcomes": pa.concat_tables(
                    [arrow_records.reactive_outcome_rows(sc, candidates, o) for o in reactive]
                ),
                "map_geometry": arrow_records.map_geometry_rows(sc),
                "candidate_paths": arrow_records.candidate_path_rows(sc, candidates),
                "recorded_traffic_paths": arrow_records.recorded_traffic_path_rows(sc),
                "reactive_traffic_paths": arrow_records.reactive_traffic_path_rows(sc, candidates, traffic),
            }
        except Exception as exc:  # recorded in `failures`, the run goes on
            failures.append((sc.scenario_id, "scenario", _reason(exc)))
            continue
        for name, table in own.items():  # all of a scenario's rows or none
            parts[name].append(table)
    return ShardResult(_concat(parts), tuple(failures))


def support_statistics(tasks: Sequence[ScenarioTask], config: PlannerConfig) -> list[float]:
    """Per development scenario: the largest over candidates of the distance to the nearest AV mode.

    Scenarios without candidates are included with 0, covered at any threshold (`planner.support`).
    """
    out = []
    for task in tasks:
        if task.joint is None:
            raise ValueError(
                f"support statistics need a joint forecast for scenario {task.scenario.scenario_id}"
            )
        candidates = generate_candidates(task.scenario, config)
        out.append(scenario_support_statistic(candidate_min_distance_m(candidates, task.joint)))
    return out


def run_fact_shard(
    run_id: str,
    tasks: Sequence[ScenarioTask],
    support_threshold_m: float,
    settings: Sequence[Setting],
    config: PlannerConfig,
    fixed_mode: int | None = CONSTANT_VELOCITY_MODE,
) -> ShardResult:
    """Forecast-dependent records of one run for a shard of evaluation scenarios.

    `fixed_mode` is the control arm's fixed pair (None: every mode re-paired), see `planner.selection.decide`.
    """
    parts: dict[str, list[pa.Table]] = defaultdict(list)
    failures = []
    for task in tasks:
        sc = task.scenario
        if task.joint is None or task.marginal is None:
            raise ValueError(f"run facts need joint and marginal forecasts for scenario {sc.scenario_id}")
        try:
            candidates = generate_candidates(sc, config)
            scores, decisions = score_and_decide(
                sc, candidates, task.joint, task.marginal, support_threshold_m, settings, config, fixed_mode
            )
            own = dict(arrow_records.run_fact_tables(run_id, sc, candidates, task.joint, scores, decisions))
            metrics = [
                arrow_records.forecast_metric_rows(
                    run_id, sc.scenario_id, "joint", joint_forecast_metrics(sc, task.joint)
                ),
                arrow_records.forecast_metric_rows(
                    run_id, sc.scenario_id, "marginal", marginal_forecast_metrics(sc, task.marginal)
                ),
            ]
        except Exception as exc:  # recorded in `failures`, the run goes on
            failures.append((sc.scenario_id, "planner", _reason(exc)))
            continue
        # A scenario that fails at any step (even the metrics, e.g. no future step) contributes nothing.
        for name, table in own.items():
            parts[name].append(table)
        parts["forecast_metrics"].extend(metrics)
    return ShardResult(_concat(parts), tuple(failures))


def _reason(exc: Exception) -> str:
    frame = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
    where = f" ({frame.filename.rsplit('/', 1)[-1]}:{frame.lineno})" if frame else ""
    return f"{type(exc).__name__}: {exc}{where}"
