"""Reactive outcomes per scenario beside the rest of a scenario-run's work, side by side (issue 15, "Speed").

Usage: `python benchmarks/bench_reactive.py [--root DIR] [--n-val 20] [--repeats 3]`. Without `--root`
a small synthetic world is written into a temporary folder (the demo's generator settings); with
`--root` its val/ scenarios are read (a synthetic world root uses the world's rule, any root can be
timed under IDM log replay). Per scenario, in one process, best of `--repeats`:

- rest: what one scenario-run costs without reactive outcomes: candidates, recorded outcomes (every
  footprint scale, horizon and clearance reading), `score_and_decide` at every study setting with
  constant-velocity-family forecasts, and the Arrow rows of both;
- reactive: the rollout of every candidate (each rule; the synthetic world's rule reads the
  scenario's state at t = 49 from beside the world on every call, as an ingest does once per
  scenario), reactive outcomes at every footprint scale, horizon and reading, and their Arrow rows
  (outcomes and deviating paths).

The target: reactive adds at most the rest, i.e. (rest + reactive) / rest <= 2. Reactive outcomes are
per scenario and shared by every run, so a study of R runs pays reactive / R per scenario-run; both
ratios are printed. This "rest" is the planner's work only; `bench_reactive_whole.py` measures the
same ratio against a whole evaluation (forecast reading, metrics, writes and marts included).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ingest import arrow_records
from ingest.external_forecasts import marginals_of_joint
from planner.candidates import generate_candidates
from planner.config import PlannerConfig
from planner.evaluate import score_and_decide
from planner.log_replay import idm_log_replay
from planner.outcomes import score_recorded_outcomes_by_reading
from planner.reactive_outcomes import score_reactive_outcomes_by_reading
from planner.settings import study_settings
from records.decisions import CandidateSet
from records.forecast import JointForecast
from records.reactive import ReactiveTraffic
from records.scenario import CURRENT_STEP, N_FUTURE_STEPS, STEP_S, Scenario
from scenarios.cache import load_scenarios
from scenarios.splits import list_scenario_dirs
from scenarios.synth.rollout import SyntheticRollouts, is_synthetic_world
from scenarios.synth.world import write_synthetic_world

SPEED_FACTORS = np.array([1.0, 0.0, 0.5, 0.8, 1.2, 1.5])
PROBS = np.array([0.3, 0.1, 0.15, 0.15, 0.15, 0.15])
DEMO_RUNS = 6  # configs/demo.toml: 2 training sizes x 3 seeds


def speed_forecast(sc: Scenario) -> JointForecast:
    """Six scene modes: every agent at a scaled copy of its last velocity (mode 0 = constant velocity)."""
    t_s = STEP_S * np.arange(1, N_FUTURE_STEPS + 1)
    start = sc.history_xy_m[:, CURRENT_STEP]
    velocity = sc.history_velocity_mps[:, CURRENT_STEP]
    xy = (
        start[None, :, None]
        + SPEED_FACTORS[:, None, None, None] * velocity[None, :, None] * t_s[None, None, :, None]
    )
    return JointForecast(av_xy_m=xy[:, 0], traffic_xy_m=xy[:, 1:], probs=PROBS)


def best_of(repeats: int, work: Callable[[], object]) -> float:
    """Smallest wall time of `repeats` calls (s)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        work()
        times.append(time.perf_counter() - start)
    return min(times)


def rest_of_scenario_run(sc: Scenario, config: PlannerConfig) -> None:
    """Candidates, recorded outcomes and one run's scores and decisions, with their Arrow rows."""
    cands = generate_candidates(sc, config)
    for outcomes in score_recorded_outcomes_by_reading(sc, cands, config):
        arrow_records.recorded_outcome_rows(sc, cands, outcomes)
    joint = speed_forecast(sc)
    scores, decisions = score_and_decide(
        sc, cands, joint, marginals_of_joint(joint), 1.0, study_settings(), config
    )
    arrow_records.run_fact_tables("bench", sc, cands, joint, scores, decisions)


def reactive_work(
    sc: Scenario, cands: CandidateSet, config: PlannerConfig, rollout: Callable[..., ReactiveTraffic]
) -> None:
    """Rollout, reactive outcomes and their Arrow rows (the candidates are the rest's)."""
    traffic = rollout(sc, cands.xy_m, cands.heading_rad)
    for outcomes in score_reactive_outcomes_by_reading(sc, cands, traffic, config):
        arrow_records.reactive_outcome_rows(sc, cands, outcomes)
    arrow_records.reactive_traffic_path_rows(sc, cands, traffic)


def main() -> None:
    """Time both parts per scenario and print them side by side."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--root", type=Path, default=None)
    parser.add_argument("--n-val", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    config = PlannerConfig()
    with tempfile.TemporaryDirectory() as tmp:
        root = args.root
        if root is None:
            root = Path(tmp) / "world"
            write_synthetic_world(root, n_train=0, n_val=args.n_val, seed=7, progress=False)
        scenarios = load_scenarios(
            list_scenario_dirs(root, "val")[: args.n_val], cache_dir=None, progress=False
        )
        rules: dict[str, Callable[..., ReactiveTraffic]] = {
            "idm_log_replay": lambda sc, xy, h: idm_log_replay(sc, xy, h, config=config)
        }
        if is_synthetic_world(root):
            # every call reads the scenario's state at t = 49, as an ingest does once per scenario
            world = SyntheticRollouts(root, cache_size=0)
            rules["synthetic_world"] = world.reactive_traffic
        report(scenarios, rules, config, args.repeats)


def report(
    scenarios: list[Scenario],
    rules: dict[str, Callable[..., ReactiveTraffic]],
    config: PlannerConfig,
    repeats: int,
) -> None:
    """Time the rest and each rule's reactive work per scenario, one after the other; print them side by side.

    Per scenario the parts are timed in turn (best of `repeats` each), so a slower stretch of a
    shared machine slows both sides alike.
    """
    cands = [generate_candidates(sc, config) for sc in scenarios]
    rest = np.zeros(len(scenarios))
    reactive = {rule: np.zeros(len(scenarios)) for rule in rules}
    rollout_s = {rule: np.zeros(len(scenarios)) for rule in rules}
    for k, (sc, c) in enumerate(zip(scenarios, cands, strict=True)):
        rest[k] = best_of(repeats, lambda sc=sc: rest_of_scenario_run(sc, config))
        for rule, rollout in rules.items():
            reactive[rule][k] = best_of(
                repeats, lambda sc=sc, c=c, r=rollout: reactive_work(sc, c, config, r)
            )
            rollout_s[rule][k] = best_of(repeats, lambda sc=sc, c=c, r=rollout: r(sc, c.xy_m, c.heading_rad))
    n_cand = np.mean([len(c.candidate_ids) for c in cands])
    n_traffic = np.mean([sc.n_traffic for sc in scenarios])
    print(f"{len(scenarios)} scenarios: {n_cand:.0f} candidates, {n_traffic:.1f} traffic actors on average")
    print(
        "rest of a scenario-run (candidates, recorded outcomes, decisions, rows): "
        f"{1e3 * rest.mean():.1f} ms mean, {1e3 * np.median(rest):.1f} ms median"
    )
    for rule in rules:
        work = reactive[rule]
        whole = (rest.sum() + work.sum()) / rest.sum()
        shared = (rest.sum() + work.sum() / DEMO_RUNS) / rest.sum()
        print(
            f"{rule}: reactive {1e3 * work.mean():.1f} ms mean per scenario (rollout "
            f"{1e3 * rollout_s[rule].mean():.1f} ms, scoring and rows "
            f"{1e3 * (work - rollout_s[rule]).mean():.1f} ms)"
        )
        print(
            f"  (rest + reactive) / rest = {whole:.2f}x per scenario-run; {shared:.2f}x with reactive "
            f"shared by the demo's {DEMO_RUNS} runs; worst scenario {(work / rest).max():.2f}x its rest"
        )


if __name__ == "__main__":
    main()
