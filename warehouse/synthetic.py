"""A random but well-formed warehouse, so analysis and figures can be built and tested without models.

Every table gets rows that satisfy the schema and the study's identities: probabilities sum to 1,
decisions are the argmin (ties broken by candidate id) of expected costs recomputed from the same
weight formula as the `candidate_weights` view, joint and control share support and fallback, and
regrets are cost minus the route minimum (so identical selections give exact-zero differences).
Generation is vectorized over all candidates of a run; one shard is written per run.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa

from planner.settings import FOOTPRINT_SCALES, OUTCOME_HORIZONS_S, Setting, study_settings
from warehouse.connection import connect
from warehouse.writers import write_dimension, write_shard

N_MODES = 6
# The paper's fixed stratum mixture of 1,400 evaluation scenarios; True where the stratum has several routes.
STRATA = (
    ("converging_intersection_multi", 672, True),
    ("converging_other_multi", 28, True),
    ("converging_single", 56, False),
    ("nonconverging_intersection_multi", 462, True),
    ("other_multi", 14, True),
    ("single_route_control", 168, False),
)
CITIES = ("austin", "dearborn", "miami", "palo-alto", "pittsburgh", "washington-dc")
N_PATH_TRACKS = 3  # traffic tracks per forecast_paths scene: enough for the viewer, small on disk


def _strings(values: Sequence[str], index: np.ndarray) -> pa.Array:
    """values[index] as an Arrow string array, gathered in C++ (no per-row Python objects)."""
    return pa.array(list(values), type=pa.string()).take(pa.array(np.asarray(index, dtype=np.int64)))


def stratum_counts(n_scenarios: int) -> np.ndarray:
    """Scenarios per stratum in the paper's proportions (largest remainder).

    Each stratum gets >= 1 when possible.
    """
    weights = np.array([count for _, count, _ in STRATA], dtype=np.float64)
    exact = weights / weights.sum() * n_scenarios
    counts = np.floor(exact).astype(np.int64)
    if n_scenarios >= len(STRATA):
        counts = np.maximum(counts, 1)
    while counts.sum() > n_scenarios:
        counts[np.argmax(counts)] -= 1
    order = np.argsort(-(exact - np.floor(exact)), kind="stable")
    k = 0
    while counts.sum() < n_scenarios:
        counts[order[k % len(STRATA)]] += 1
        k += 1
    return counts


def conditioned_weights(
    p: np.ndarray, distance_m: np.ndarray, tau_m: np.ndarray, coupling_lambda: np.ndarray
) -> np.ndarray:
    """Both arms' traffic-scene weights, Eq. (4) (joint) and Eq. (5) collapsed (control).

    Shapes: p (C, M) (each candidate's scenario probabilities), distance_m (C, M), tau_m and
    coupling_lambda (T,) -> (T, 2, C, M), arm 0 joint, arm 1 control. Same formula as the
    `candidate_weights` view, including the per-candidate minimum-distance shift.
    """
    excess = distance_m - distance_m.min(axis=1, keepdims=True)
    pk = p[None] * np.exp(-excess[None] / tau_m[:, None, None])  # (T, C, M)
    fixed = pk[..., 0]
    learned = pk[..., 1:].sum(axis=-1)
    learned_p = p[:, 1:].sum(axis=-1)
    normalizer = (fixed + learned)[..., None]
    joint = pk / normalizer
    lam = coupling_lambda[:, None, None]
    relative = np.divide(
        p[:, 1:], learned_p[:, None], out=np.zeros_like(p[:, 1:]), where=learned_p[:, None] > 0
    )
    control = np.empty_like(pk)
    control[..., 0] = fixed
    control[..., 1:] = (1 - lam) * pk[..., 1:] + lam * relative[None] * learned[..., None]
    return np.stack([joint, control / normalizer], axis=1)


def _segment_argmin(cost: np.ndarray, starts: np.ndarray, route_of: np.ndarray) -> np.ndarray:
    """(X, C) costs, candidates contiguous per route -> (X, R) index of the lowest cost.

    Ties go to the lowest index.
    """
    seg_min = np.minimum.reduceat(cost, starts, axis=1)
    index = np.broadcast_to(np.arange(cost.shape[1]), cost.shape)
    masked = np.where(cost == seg_min[:, route_of], index, cost.shape[1])
    return np.minimum.reduceat(masked, starts, axis=1)


def _rank_changed(
    joint: np.ndarray, control: np.ndarray, starts: np.ndarray, route_of: np.ndarray
) -> np.ndarray:
    """(X, C) costs of both arms -> (X, R) whether the (cost, candidate id) order within a route differs."""
    index = np.arange(joint.shape[1])
    out = np.empty((joint.shape[0], starts.size), dtype=bool)
    for x in range(joint.shape[0]):
        order_j = np.lexsort((index, joint[x], route_of))
        order_c = np.lexsort((index, control[x], route_of))
        out[x] = np.logical_or.reduceat(order_j != order_c, starts)
    return out


class _World:
    """Scenario-level layout shared by all runs: scenarios, routes and candidates as flat arrays."""

    def __init__(self, rng: np.random.Generator, n_scenarios: int, n_support_dev: int) -> None:
        counts = stratum_counts(n_scenarios)
        stratum = np.repeat(np.arange(len(STRATA)), counts)
        stratum = np.concatenate([stratum, rng.integers(0, len(STRATA), n_support_dev)])
        self.n = stratum.size
        self.scenario_ids = [f"syn-{k:05d}" for k in range(self.n)]
        self.stratum = stratum
        self.split_role = np.r_[np.zeros(n_scenarios, np.int64), np.ones(n_support_dev, np.int64)]
        multi = np.array([m for _, _, m in STRATA])[stratum]
        self.n_routes = np.where(multi, rng.integers(2, 5, self.n), 1)
        self.route_scenario = np.repeat(np.arange(self.n), self.n_routes)
        self.route_local = np.concatenate([np.arange(r) for r in self.n_routes])
        self.n_candidates = rng.integers(2, 9, self.route_scenario.size)
        self.cand_route = np.repeat(np.arange(self.route_scenario.size), self.n_candidates)
        self.cand_scenario = self.route_scenario[self.cand_route]
        self.cand_local = np.concatenate([np.arange(c) for c in self.n_candidates])
        self.route_starts = np.r_[0, np.cumsum(self.n_candidates)[:-1]]
        route_first = np.r_[0, np.cumsum(self.n_routes)[:-1]]
        scen_first_cand = self.route_starts[route_first]
        self.cand_index_in_scenario = np.arange(self.cand_route.size) - scen_first_cand[self.cand_scenario]
        self.route_names = [f"r{j}" for j in range(4)]
        # Ids sort like the candidate order within a route, so the index is the tie-break key.
        self.cand_names = [f"r{j}/c{i:02d}" for j in range(4) for i in range(8)]
        self.cand_name_index = self.route_local[self.cand_route] * 8 + self.cand_local
        c = self.cand_route.size
        self.accel_mps2 = rng.choice(np.linspace(-4, 2, 7), c)
        self.offset_m = rng.choice([-0.75, 0.0, 0.75], c)
        self.progress_m = np.clip(40 + 12 * self.accel_mps2 + rng.normal(0, 3, c), 0, None)
        self.progress_cost = -self.progress_m / 50
        self.comfort_cost = (self.accel_mps2 / 4) ** 2 + rng.uniform(0, 0.2, c)

    def keys(self) -> dict[str, pa.Array]:
        return {
            "scenario_id": _strings(self.scenario_ids, self.cand_scenario),
            "candidate_id": _strings(self.cand_names, self.cand_name_index),
        }


def _dimension_tables(
    world: _World, rng: np.random.Generator, scales: np.ndarray, horizons: np.ndarray
) -> dict[str, pa.Table]:
    n, r, c = world.n, world.route_scenario.size, world.cand_route.size
    scenarios = pa.table(
        {
            "scenario_id": pa.array(world.scenario_ids, pa.string()),
            "split_role": _strings(("evaluation", "support_dev"), world.split_role),
            "stratum": _strings([s for s, _, _ in STRATA], world.stratum),
            "city": _strings(CITIES, rng.integers(0, len(CITIES), n)),
            "n_traffic": pa.array(rng.integers(0, 49, n).astype(np.int32)),
            "n_routes": pa.array(world.n_routes.astype(np.int32)),
            "future_availability": pa.array(rng.uniform(0.4, 1.0, n)),
            "source_path": pa.nulls(n, pa.string()),
        }
    )
    routes = pa.table(
        {
            "scenario_id": _strings(world.scenario_ids, world.route_scenario),
            "route_id": _strings(world.route_names, world.route_local),
            "route_index": pa.array(world.route_local.astype(np.int32)),
            "length_m": pa.array(rng.uniform(30, 120, r)),
            "n_candidates": pa.array(world.n_candidates.astype(np.int32)),
        }
    )
    candidates = pa.table(
        {
            **world.keys(),
            "route_id": _strings(world.route_names, world.route_local[world.cand_route]),
            "candidate_index": pa.array(world.cand_index_in_scenario.astype(np.int32)),
            "accel_target_mps2": pa.array(world.accel_mps2),
            "lateral_offset_m": pa.array(world.offset_m),
            "progress_m": pa.array(world.progress_m),
            "progress_cost": pa.array(world.progress_cost),
            "comfort_cost": pa.array(world.comfort_cost),
        }
    )
    # Recorded outcomes (S, H, C): overlaps grow with footprint and horizon.
    s, h = scales.size, horizons.size
    latent = rng.uniform(0, 1, c)
    overlap = latent[None, None] < 0.12 * scales[:, None, None] * (horizons[None, :, None] / 6.0)
    clearance = (
        rng.uniform(0, 0.3, c)[None, None] * scales[:, None, None] * np.sqrt(horizons[None, :, None] / 6.0)
    )
    cost = 100 * overlap + 10 * clearance + (world.progress_cost + world.comfort_cost)[None, None]
    route_min = np.minimum.reduceat(cost, world.route_starts, axis=2)[..., world.cand_route]
    keys = world.keys()
    outcomes = pa.table(
        {
            "scenario_id": pa.concat_arrays([keys["scenario_id"]] * (s * h)),
            "candidate_id": pa.concat_arrays([keys["candidate_id"]] * (s * h)),
            "footprint_scale": pa.array(np.repeat(scales, h * c)),
            "horizon_s": pa.array(np.tile(np.repeat(horizons, c), s)),
            "overlap": pa.array(overlap.ravel()),
            "clearance_cost": pa.array(clearance.ravel()),
            "cost": pa.array(cost.ravel()),
            "regret": pa.array(np.maximum(cost - route_min, 0.0).ravel()),
        }
    )
    path_t = np.arange(7.0)
    speed = rng.uniform(3, 15, c)
    xy = np.stack(
        [
            speed[:, None] * path_t,
            world.offset_m[:, None] + 0.1 * world.route_local[world.cand_route][:, None] * path_t**2,
        ],
        axis=-1,
    )
    candidate_paths = pa.table({**keys, "xy_m": _fixed_lists(xy.reshape(c, -1))})
    lane_xy = np.stack(
        [
            np.linspace(-20, 80, 8)[None].repeat(2 * n, 0),
            np.repeat([[-1.8], [1.8]], n, 1).reshape(-1, 1).repeat(8, 1),
        ],
        -1,
    )
    map_geometry = pa.table(
        {
            "scenario_id": _strings(world.scenario_ids, np.tile(np.arange(n), 2)),
            "element_id": _strings(("lane0/left", "lane0/right"), np.repeat([0, 1], n)),
            "kind": _strings(("lane_boundary",), np.zeros(2 * n, np.int64)),
            "xy_m": _fixed_lists(lane_xy.reshape(2 * n, -1)),
        }
    )
    return {
        "scenarios": scenarios,
        "routes": routes,
        "candidates": candidates,
        "recorded_outcomes": outcomes,
        "candidate_paths": candidate_paths,
        "map_geometry": map_geometry,
    }


def _fixed_lists(rows: np.ndarray) -> pa.Array:
    """(K, W) -> K float32 lists of width W."""
    k, w = rows.shape
    offsets = pa.array(np.arange(k + 1, dtype=np.int32) * w)
    return pa.ListArray.from_arrays(offsets, pa.array(rows.astype(np.float32).ravel()))


def _run_tables(
    world: _World,
    rng: np.random.Generator,
    run_id: str,
    settings: Sequence[Setting],
    scales: np.ndarray,
) -> dict[str, pa.Table]:
    """Every fact table of one run, with decisions consistent with `conditioned_weights`."""
    n, c, r = world.n, world.cand_route.size, world.route_scenario.size
    probs = rng.dirichlet(np.r_[0.6, np.full(N_MODES - 1, 1.2)], n)  # (n, M)
    probs /= probs.sum(axis=1, keepdims=True)
    # AV modes near some candidates: distances shrink for a candidate-specific favourite mode.
    distance = rng.gamma(2.0, 2.5, (c, N_MODES))
    favourite = rng.integers(0, N_MODES, c)
    distance[np.arange(c), favourite] *= rng.uniform(0.05, 0.5, c)
    min_distance = distance.min(axis=1)
    threshold_m = float(np.quantile(min_distance, 0.97))
    supported = min_distance <= threshold_m
    route_fallback = np.logical_or.reduceat(~supported, world.route_starts)
    s = scales.size
    latent = rng.uniform(0, 1, (1, c, N_MODES))
    collision = (latent < 0.18 * scales[:, None, None]).astype(np.float64)  # (S, C, M)
    clearance = rng.uniform(0, 0.4, (1, c, N_MODES)) * scales[:, None, None]
    fb_collision = rng.uniform(0, 0.35, (1, c)) * np.minimum(scales[:, None], 1.5) / 1.5
    fb_clearance = rng.uniform(0, 0.4, (1, c)) * scales[:, None]

    taus = np.array([st.tau_m for st in settings])
    lams = np.array([st.coupling_lambda for st in settings])
    scale_index = np.searchsorted(scales, [st.footprint_scale for st in settings])
    weights = conditioned_weights(probs[world.cand_scenario], distance, taus, lams)  # (T, 2, C, M)
    scene_cost = 100 * collision + 10 * clearance  # (S, C, M)
    fixed_cost = world.progress_cost + world.comfort_cost
    expected = np.einsum("tacm,tcm->tac", weights, scene_cost[scale_index]) + fixed_cost
    marginal = (100 * fb_collision + 10 * fb_clearance)[scale_index] + fixed_cost  # (T, C)
    offline = np.where(route_fallback[world.cand_route][None, None], marginal[:, None], expected)
    t = len(settings)
    flat_expected = expected.reshape(2 * t, c)
    pre = _segment_argmin(flat_expected, world.route_starts, world.cand_route).reshape(t, 2, r)
    sel = _segment_argmin(offline.reshape(2 * t, c), world.route_starts, world.cand_route).reshape(t, 2, r)
    diff = expected[:, 1] - expected[:, 0]
    cost_changed = (
        np.maximum.reduceat(diff, world.route_starts, axis=1)
        - np.minimum.reduceat(diff, world.route_starts, axis=1)
    ) > 1e-12
    rank_changed = _rank_changed(expected[:, 0], expected[:, 1], world.route_starts, world.cand_route)

    keys = world.keys()
    run = lambda k: pa.array([run_id] * k, pa.string())  # noqa: E731
    route_keys = {
        "scenario_id": _strings(world.scenario_ids, world.route_scenario),
        "route_id": _strings(world.route_names, world.route_local),
    }
    cand_mode = np.repeat(np.arange(c), N_MODES)
    mode_keys = {
        "scenario_id": keys["scenario_id"].take(pa.array(cand_mode)),
        "candidate_id": keys["candidate_id"].take(pa.array(cand_mode)),
    }
    tables: dict[str, pa.Table] = {}
    tables["mode_probs"] = pa.table(
        {
            "run_id": run(n * N_MODES),
            "scenario_id": _strings(world.scenario_ids, np.repeat(np.arange(n), N_MODES)),
            "mode": pa.array(np.tile(np.arange(N_MODES, dtype=np.int32), n)),
            "p": pa.array(probs.ravel()),
        }
    )
    tables["av_mode_distances"] = pa.table(
        {
            "run_id": run(c * N_MODES),
            **mode_keys,
            "mode": pa.array(np.tile(np.arange(N_MODES, dtype=np.int32), c)),
            "distance_m": pa.array(distance.ravel()),
        }
    )
    tables["candidate_support"] = pa.table(
        {"run_id": run(c), **keys, "min_distance_m": pa.array(min_distance), "supported": pa.array(supported)}
    )
    tables["route_support"] = pa.table({"run_id": run(r), **route_keys, "fallback": pa.array(route_fallback)})
    tables["traffic_costs"] = pa.table(
        {
            "run_id": run(s * c * N_MODES),
            "scenario_id": pa.concat_arrays([mode_keys["scenario_id"]] * s),
            "candidate_id": pa.concat_arrays([mode_keys["candidate_id"]] * s),
            "mode": pa.array(np.tile(np.arange(N_MODES, dtype=np.int32), s * c)),
            "footprint_scale": pa.array(np.repeat(scales, c * N_MODES)),
            "collision": pa.array(collision.ravel()),
            "clearance_cost": pa.array(clearance.ravel()),
        }
    )
    tables["fallback_costs"] = pa.table(
        {
            "run_id": run(s * c),
            "scenario_id": pa.concat_arrays([keys["scenario_id"]] * s),
            "candidate_id": pa.concat_arrays([keys["candidate_id"]] * s),
            "footprint_scale": pa.array(np.repeat(scales, c)),
            "collision": pa.array(fb_collision.ravel()),
            "clearance_cost": pa.array(fb_clearance.ravel()),
        }
    )
    # Decisions flattened (T, 2, R), route fastest.
    t_idx = np.repeat(np.arange(t), 2 * r)
    a_idx = np.tile(np.repeat([0, 1], r), t)
    r_idx = np.tile(np.arange(r), 2 * t)
    pre_c, sel_c = pre.ravel(), sel.ravel()
    setting_ids = [st.setting_id for st in settings]
    tables["route_decisions"] = pa.table(
        {
            "run_id": run(t * 2 * r),
            "scenario_id": _strings(world.scenario_ids, world.route_scenario[r_idx]),
            "route_id": _strings(world.route_names, world.route_local[r_idx]),
            "setting_id": _strings(setting_ids, t_idx),
            "arm": _strings(("joint", "control"), a_idx),
            "preselected_candidate_id": _strings(world.cand_names, world.cand_name_index[pre_c]),
            "selected_candidate_id": _strings(world.cand_names, world.cand_name_index[sel_c]),
            "preselected_cost": pa.array(expected[t_idx, a_idx, pre_c]),
            "selected_cost": pa.array(offline[t_idx, a_idx, sel_c]),
            "fallback": pa.array(route_fallback[r_idx]),
        }
    )
    ct = np.repeat(np.arange(t), r)
    cr = np.tile(np.arange(r), t)
    tables["route_comparisons"] = pa.table(
        {
            "run_id": run(t * r),
            "scenario_id": _strings(world.scenario_ids, world.route_scenario[cr]),
            "route_id": _strings(world.route_names, world.route_local[cr]),
            "setting_id": _strings(setting_ids, ct),
            "cost_changed": pa.array(cost_changed.ravel()),
            "rank_changed": pa.array(rank_changed.ravel()),
        }
    )
    metric_scen = np.tile(np.arange(n), 2)
    tables["forecast_metrics"] = pa.table(
        {
            "run_id": run(2 * n),
            "scenario_id": _strings(world.scenario_ids, metric_scen),
            "forecast": _strings(("joint", "marginal"), np.repeat([0, 1], n)),
            "top1_ade_m": pa.array(rng.gamma(4, 0.4, 2 * n)),
            "min_ade_m": pa.array(rng.gamma(3, 0.3, 2 * n)),
            "miss_rate": pa.array(rng.beta(2, 5, 2 * n)),
            "diversity_m": pa.array(np.r_[rng.gamma(2, 0.5, n), rng.gamma(4, 0.8, n)]),
            "separated_modes": pa.array(rng.integers(1, 7, 2 * n).astype(np.float64)),
        }
    )
    n_tracks = 1 + N_PATH_TRACKS
    path_rows = n * N_MODES * n_tracks
    heading = rng.normal(0, 0.3, (path_rows, 1))
    speed = rng.uniform(0, 15, (path_rows, 1))
    start = rng.normal(0, 15, (path_rows, 2))
    start[::n_tracks] = 0.0  # the AV starts at the origin of its frame
    times = np.arange(7.0)[None]
    xy = np.stack(
        [start[:, :1] + speed * times * np.cos(heading), start[:, 1:] + speed * times * np.sin(heading)], -1
    )
    tables["forecast_paths"] = pa.table(
        {
            "run_id": run(path_rows),
            "scenario_id": _strings(world.scenario_ids, np.repeat(np.arange(n), N_MODES * n_tracks)),
            "forecast": _strings(("joint",), np.zeros(path_rows, np.int64)),
            "mode": pa.array(np.tile(np.repeat(np.arange(N_MODES, dtype=np.int32), n_tracks), n)),
            "track_id": _strings(
                ("AV",) + tuple(str(k) for k in range(1, n_tracks)), np.tile(np.arange(n_tracks), n * N_MODES)
            ),
            "xy_m": _fixed_lists(xy.reshape(path_rows, -1)),
        }
    )
    tables["_threshold"] = pa.table({"support_threshold_m": [threshold_m]})
    return tables


def build_synthetic_warehouse(
    path: Path | str,
    n_runs_per_size: int = 3,
    train_sizes: Sequence[int] = (1000, 5000),
    n_scenarios: int = 40,
    settings: Sequence[Setting] | None = None,
    seed: int = 0,
    *,
    n_support_dev: int = 4,
) -> Path:
    """Write a synthetic warehouse at `path` (created or extended; existing shards are skipped).

    `n_scenarios` evaluation scenarios in the paper's stratum mix plus `n_support_dev` support
    scenarios; runs `n{size}-s{k}` for every size and k < n_runs_per_size; `settings` defaults to
    the whole `study_settings()` grid (any subset is allowed). Returns `path`.
    """
    if n_scenarios < 1 or n_runs_per_size < 1 or not train_sizes:
        raise ValueError("need at least one scenario, one run per size and one training size")
    chosen = tuple(study_settings() if settings is None else settings)
    if not chosen:
        raise ValueError("settings must not be empty")
    rng = np.random.default_rng(seed)
    scales = np.array(sorted(set(FOOTPRINT_SCALES) | {st.footprint_scale for st in chosen}))
    horizons = np.array(sorted(set(OUTCOME_HORIZONS_S) | {st.horizon_s for st in chosen}))
    world = _World(rng, n_scenarios, n_support_dev)
    con = connect(path)
    try:
        from ingest.arrow_records import setting_rows  # noqa: PLC0415 (pure conversion, no stage logic)

        write_dimension(con, "settings", setting_rows(chosen))
        for table, data in _dimension_tables(world, rng, scales, horizons).items():
            write_dimension(con, table, data)
        for size in train_sizes:
            for k in range(n_runs_per_size):
                run_id = f"n{size}-s{k}"
                run_rng = np.random.default_rng([seed, size, k])
                tables = _run_tables(world, run_rng, run_id, chosen, scales)
                threshold = tables.pop("_threshold").column(0)[0].as_py()
                tables["runs"] = pa.table(
                    {
                        "run_id": [run_id],
                        "train_size": pa.array([size], pa.int32()),
                        "seed": pa.array([k], pa.int32()),
                        "source": ["trained"],
                        "joint_checkpoint": [f"synthetic/{run_id}/joint.pt"],
                        "marginal_checkpoint": [f"synthetic/{run_id}/marginal.pt"],
                        "support_threshold_m": [threshold],
                        "n_params_joint": pa.array([120_606], pa.int32()),
                        "n_params_marginal": pa.array([151_174], pa.int32()),
                        "config_json": ['{"synthetic": true}'],
                    }
                )
                write_shard(con, run_id, "synthetic", tables)
    finally:
        con.close()
    return Path(path)
