"""A tiny hand-made warehouse with the contract's columns, for figure tests.

Views of the real warehouse (route_contrasts, scenario_effects, ...) are plain tables here; the
aggregate ones are derived from the finer ones with SQL so they stay consistent.
"""

from __future__ import annotations

from pathlib import Path

import duckdb
import numpy as np
import polars as pl

TAUS_M = (0.25, 1.0, 4.0, 16.0)
LAMBDAS = (0.0, 0.5, 1.0)
TRAIN_SIZES = (1000, 5000)
SEEDS = (17, 29)
N_SCENARIOS = 3
N_ROUTES = 2
N_CANDIDATES = 3
N_MODES = 6
TRAFFIC = ("t1", "t2")


def setting_id(tau_m: float, lam: float) -> str:
    """Same format as the planner's ids."""
    return f"tau{tau_m:g}-lam{lam:g}-fp1-h6"


def _path(rng: np.random.Generator, start: tuple[float, float], heading: float, speed: float) -> list[float]:
    t = np.arange(7.0)
    curve = rng.normal(0, 0.02)
    x = start[0] + speed * t * np.cos(heading + curve * t)
    y = start[1] + speed * t * np.sin(heading + curve * t)
    return np.stack([x, y], axis=1).ravel().astype(np.float32).tolist()


def build_handmade_warehouse(path: Path, seed: int = 0, with_intervals: bool = True) -> Path:
    """Write the warehouse at `path` and return it; 4 runs x 3 scenarios x 2 routes x 3 candidates."""
    rng = np.random.default_rng(seed)
    settings = [
        {
            "setting_id": setting_id(t, lam),
            "tau_m": t,
            "coupling_lambda": lam,
            "footprint_scale": 1.0,
            "horizon_s": 6.0,
            "kind": "grid",
        }
        for t in TAUS_M
        for lam in LAMBDAS
    ]
    runs = [{"run_id": f"r{size}-{s}", "train_size": size, "seed": s} for size in TRAIN_SIZES for s in SEEDS]
    scenarios = [f"sc{k}" for k in range(N_SCENARIOS)]
    routes = [(sc, f"{sc}/route{r}") for sc in scenarios for r in range(N_ROUTES)]
    cands = [(sc, rt, f"{rt}/a{c}") for sc, rt in routes for c in range(N_CANDIDATES)]

    mode_probs, contrasts, decisions, weights, conc, fpaths = [], [], [], [], [], []
    for run in runs:
        for sc in scenarios:
            p = rng.dirichlet(np.ones(N_MODES))
            mode_probs += [
                {"run_id": run["run_id"], "scenario_id": sc, "mode": m, "p": float(p[m])}
                for m in range(N_MODES)
            ]
            for m in range(N_MODES):
                fpaths.append(
                    {
                        "run_id": run["run_id"],
                        "scenario_id": sc,
                        "forecast": "joint",
                        "mode": m,
                        "track_id": "AV",
                        "xy_m": _path(rng, (0, 0), 0.05 * (m - 2), 4 + m),
                    }
                )
                for k, tr in enumerate(TRAFFIC):
                    fpaths.append(
                        {
                            "run_id": run["run_id"],
                            "scenario_id": sc,
                            "forecast": "joint",
                            "mode": m,
                            "track_id": tr,
                            "xy_m": _path(rng, (20 + 5 * k, -10 + 20 * k), 1.6 + 0.1 * m, 3.0),
                        }
                    )
        for st in settings:
            for sc, rt in routes:
                lam = st["coupling_lambda"]
                changed = bool(lam > 0 and rng.random() < 0.5)
                rj, rc = float(rng.exponential()), float(rng.exponential())
                contrasts.append(
                    {
                        "run_id": run["run_id"],
                        "train_size": run["train_size"],
                        "seed": run["seed"],
                        "scenario_id": sc,
                        "stratum": "s",
                        "route_id": rt,
                        "setting_id": st["setting_id"],
                        "tau_m": st["tau_m"],
                        "coupling_lambda": lam,
                        "footprint_scale": 1.0,
                        "horizon_s": 6.0,
                        "cost_changed": bool(lam > 0),
                        "rank_changed": changed or bool(lam > 0 and rng.random() < 0.3),
                        "preselection_changed": changed,
                        "selection_changed": changed,
                        "fallback": False,
                        "regret_joint": rj,
                        "regret_control": rc if changed else rj,
                        "overlap_joint": False,
                        "overlap_control": False,
                    }
                )
                route_cands = [c for c in cands if c[1] == rt]
                pick_j = route_cands[0][2]
                pick_c = route_cands[1][2] if changed else pick_j
                for arm, pick in (("joint", pick_j), ("control", pick_c)):
                    decisions.append(
                        {
                            "run_id": run["run_id"],
                            "scenario_id": sc,
                            "route_id": rt,
                            "setting_id": st["setting_id"],
                            "arm": arm,
                            "preselected_candidate_id": pick,
                            "selected_candidate_id": pick,
                            "preselected_cost": 1.0,
                            "selected_cost": 1.0,
                            "fallback": False,
                        }
                    )
                for _, _, cid in route_cands:
                    nj, nc = 1 + 2 * rng.random(), 3 + 2 * rng.random()
                    conc.append(
                        {
                            "run_id": run["run_id"],
                            "scenario_id": sc,
                            "route_id": rt,
                            "candidate_id": cid,
                            "setting_id": st["setting_id"],
                            "neff_joint": nj,
                            "neff_control": nc,
                            "kl_joint_control": 0.5,
                            "tv_joint_control": 0.3,
                        }
                    )
                    for arm in ("joint", "control"):
                        w = rng.dirichlet(np.ones(N_MODES))
                        weights += [
                            {
                                "run_id": run["run_id"],
                                "scenario_id": sc,
                                "route_id": rt,
                                "candidate_id": cid,
                                "setting_id": st["setting_id"],
                                "arm": arm,
                                "mode": m,
                                "weight": float(w[m]),
                            }
                            for m in range(N_MODES)
                        ]
    geometry = []
    for sc in scenarios:
        for k, y in enumerate((-1.8, 1.8, 5.4)):
            geometry.append(
                {
                    "scenario_id": sc,
                    "element_id": f"b{k}",
                    "kind": "lane_boundary",
                    "xy_m": [-10.0, y, 60.0, y],
                }
            )
        geometry += [
            {
                "scenario_id": sc,
                "element_id": "c0",
                "kind": "lane_centerline",
                "xy_m": [-10.0, 0.0, 60.0, 0.0],
            },
            {
                "scenario_id": sc,
                "element_id": "x0",
                "kind": "crosswalk",
                "xy_m": [30.0, -2.0, 34.0, -2.0, 34.0, 6.0, 30.0, 6.0, 30.0, -2.0],
            },
        ]
    cpaths = [
        {"scenario_id": sc, "candidate_id": cid, "xy_m": _path(rng, (0, 0), 0.0, 4.0 + 2 * i % 3)}
        for i, (sc, _, cid) in enumerate(cands)
    ]
    candidates = [
        {
            "scenario_id": sc,
            "candidate_id": cid,
            "route_id": rt,
            "candidate_index": i,
            "accel_target_mps2": float(i % 3 - 1),
            "lateral_offset_m": 0.0,
        }
        for i, (sc, rt, cid) in enumerate(cands)
    ]

    path.unlink(missing_ok=True)
    con = duckdb.connect(str(path))
    frames = {
        "settings": pl.DataFrame(settings),
        "runs": pl.DataFrame(runs),
        "mode_probs": pl.DataFrame(mode_probs),
        "route_contrasts": pl.DataFrame(contrasts),
        "route_decisions": pl.DataFrame(decisions),
        "candidate_weights": pl.DataFrame(weights),
        "candidate_concentration": pl.DataFrame(conc),
        "forecast_paths": pl.DataFrame(fpaths),
        "map_geometry": pl.DataFrame(geometry),
        "candidate_paths": pl.DataFrame(cpaths),
        "candidates": pl.DataFrame(candidates),
    }
    for name, frame in frames.items():
        con.register("frame_view", frame.to_arrow())
        con.execute(f"create table {name} as select * from frame_view")
        con.unregister("frame_view")
    for name in ("map_geometry", "candidate_paths", "forecast_paths"):
        con.execute(f"alter table {name} alter xy_m type FLOAT[]")
    # No rows: every run keeps mode 0 as its fixed pair, as the package's own runs do.
    con.execute("create table run_controls (run_id varchar primary key, fixed_mode integer)")
    con.execute("""
        create table scenario_effects as
        select run_id, train_size, seed, scenario_id, stratum, setting_id,
               avg(regret_joint) as regret_joint, avg(regret_control) as regret_control,
               avg(regret_control) - avg(regret_joint) as regret_diff
        from route_contrasts group by all""")
    con.execute("""
        create table run_effects as
        select e.run_id, e.train_size, e.seed, e.setting_id, count(*) as n_scenarios,
               avg(e.regret_diff) as regret_diff, any_value(c.rate) as selection_change_rate,
               any_value(c.n_routes) as n_routes
        from scenario_effects e
        join (select run_id, setting_id, avg(selection_changed::INT) as rate, count(*) as n_routes
              from route_contrasts group by all) c using (run_id, setting_id)
        group by all""")
    if with_intervals:
        con.execute("""
            create table intervals as
            select 'regret_diff' as estimand, setting_id, train_size, run_id, 'fixed_run' as method,
                   regret_diff as estimate, regret_diff - 0.3 as lo, regret_diff + 0.3 as hi,
                   100 as replicates, 0::BIGINT as seed
            from run_effects
            union all
            select 'regret_diff', setting_id, train_size, null, 'seed_t',
                   avg(regret_diff), avg(regret_diff) - 0.4, avg(regret_diff) + 0.4, 100, 0::BIGINT
            from run_effects group by setting_id, train_size""")
    con.close()
    return path
