"""The synthetic traffic model's static part: agent plans, constants, and who interacts with whom.

Every agent (the AV at index 0, vehicles, cyclists, pedestrians) moves along a fixed path by arc
length. Two kinds of interaction, both tabulated here once per scene as sparse pair lists:
- following: agents whose paths share lanes see each other as leaders on the shared stretch;
- conflicts: where paths cross or merge (turn lanes inside a junction, crosswalks), the agent that
  gives way treats a stopped obstacle before the conflict point as its leader while the other party
  approaches and has not cleared it.
The dynamics (IDM, the conflict gates, gap acceptance towards the AV) are `dynamics`; who gives way
is drawn by `decisions`; `continuation` runs the history and the future from the state at t = 49.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from records.arrays import NDArrayBool, NDArrayFloat, NDArrayInt
from scenarios.synth import geometry as geo
from scenarios.synth.roads import RoadNetwork

STEP_S = 0.1
N_STEPS = 110
CURRENT_STEP = 49
N_FUTURE_STEPS = N_STEPS - CURRENT_STEP - 1
PATH_SPACING_M = 0.5
CONFLICT_RADIUS_M = 1.2
LOOKAHEAD_S = 5.0
MAX_WAIT_S = 8.0
COMFORT_BRAKE_MPS2 = 6.0
BRAKE_MPS2 = 2.0  # IDM comfortable deceleration
ARRIVAL_NOISE_S = 0.8
KIND_LENGTH_M = {"vehicle": 4.6, "bus": 12.0, "cyclist": 1.9, "motorcyclist": 2.2, "pedestrian": 0.6}


@dataclass(frozen=True)
class AgentPlan:
    """One agent's path and driving style, as the scene composer chose them.

    `path_m` is (K, 2) at `PATH_SPACING_M`; `lane_ids`/`lane_offsets_m` say where each lane starts
    along it (empty for pedestrians, who walk crosswalk lines). A `held` agent stands still throughout
    (queued at a red light, waiting at a kerb, parked). `lookahead_s` sets the agent's approach
    window (`dynamics.gates`: within v * lookahead_s + 8 m of a conflict), `LOOKAHEAD_S` unless the
    scene's profile shortens it.
    """

    kind: str
    path_m: NDArrayFloat
    lane_ids: tuple[int, ...]
    lane_offsets_m: tuple[float, ...]
    s0_m: float
    speed0_mps: float
    desired_mps: float
    lateral_m: float = 0.0
    held: bool = False
    lookahead_s: float = LOOKAHEAD_S


@dataclass(frozen=True)
class SimResult:
    """Simulated states for N agents over T = 110 steps, and the decisions taken at conflicts.

    `on_map[n, t]` is False once agent n has run off the end of its path (left the mapped area).
    The decisions are the ones in force after t = 49: `av_conflict[n]`: agent n's path conflicts
    with the AV's; `av_goes[n]`: the AV does not give way to n; `responsive[n]`: n answers the AV's
    observed motion; `yields_to_av[n]`: n's intended answer (`av_goes` when responsive, else its own
    draw; a responsive agent's actual behaviour follows the AV's motion, see `dynamics`).
    """

    xy_m: NDArrayFloat  # (N, T, 2)
    heading_rad: NDArrayFloat  # (N, T)
    velocity_mps: NDArrayFloat  # (N, T, 2)
    on_map: NDArrayBool  # (N, T)
    av_conflict: NDArrayBool  # (N,)
    av_goes: NDArrayBool  # (N,)
    yields_to_av: NDArrayBool  # (N,)
    responsive: NDArrayBool  # (N,) n answers the AV's actual motion (drawn with prob. `coupling`)


def lane_conflicts(network: RoadNetwork) -> dict[tuple[int, int], tuple[float, float]]:
    """Where junction lanes cross or merge: {(lane_a, lane_b): (s_a_m, s_b_m)} for both orders.

    Lanes that leave the same predecessor (a diverge) touch only at their start and do not conflict.
    """
    lanes = [lane for lane in network.lanes if lane.is_intersection]
    dense = [geo.resample(lane.centerline_m, 1.0) for lane in lanes]
    arcs = [geo.arc_length_m(p) for p in dense]
    table: dict[tuple[int, int], tuple[float, float]] = {}
    for a in range(len(lanes)):
        for b in range(a + 1, len(lanes)):
            if set(lanes[a].predecessors) & set(lanes[b].predecessors):
                continue
            dist = np.hypot(*(dense[a][:, None, :] - dense[b][None, :, :]).transpose(2, 0, 1))
            ia, ib = np.unravel_index(np.argmin(dist), dist.shape)
            if dist[ia, ib] < CONFLICT_RADIUS_M:
                sa, sb = float(arcs[a][ia]), float(arcs[b][ib])
                table[(lanes[a].lane_id, lanes[b].lane_id)] = (sa, sb)
                table[(lanes[b].lane_id, lanes[a].lane_id)] = (sb, sa)
    return table


def _segment_crossing(path_m: NDArrayFloat, line_m: NDArrayFloat) -> tuple[float, float] | None:
    """First crossing of a (K, 2) path with a (2, 2) segment: (s along path, s along segment) or None."""
    p, r = path_m[:-1], np.diff(path_m, axis=0)
    q, w = line_m[0], line_m[1] - line_m[0]
    denom = r[:, 0] * w[1] - r[:, 1] * w[0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((q[0] - p[:, 0]) * w[1] - (q[1] - p[:, 1]) * w[0]) / denom
        u = ((q[0] - p[:, 0]) * r[:, 1] - (q[1] - p[:, 1]) * r[:, 0]) / denom
    hit = np.flatnonzero((np.abs(denom) > 1e-9) & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1))
    if hit.size == 0:
        return None
    k = hit[0]
    return (k + t[k]) * PATH_SPACING_M, float(u[k] * np.hypot(*w))


def _pair_tables(plans: list[AgentPlan], conflicts: dict) -> tuple[NDArrayFloat, ...]:
    """(N, N) tables: follow offset and shared stretch, conflict positions on both paths."""
    n = len(plans)
    follow_offset = np.full((n, n), np.nan)
    shared_from = np.full((n, n), np.inf)
    shared_to = np.full((n, n), -np.inf)
    conflict_i = np.full((n, n), np.nan)
    conflict_j = np.full((n, n), np.nan)
    offsets = [dict(zip(p.lane_ids, p.lane_offsets_m, strict=True)) for p in plans]
    conflict_lanes = {a for a, _ in conflicts}
    junction_lanes = [[lane for lane in p.lane_ids if lane in conflict_lanes] for p in plans]
    boxes = [(p.path_m.min(axis=0) - 1.0, p.path_m.max(axis=0) + 1.0) for p in plans]
    for i in range(n):
        for j in range(n):
            if i == j:
                continue
            pi, pj = plans[i], plans[j]
            if pi.kind == "pedestrian" or pj.kind == "pedestrian":
                ped, other, swap = (pj, pi, False) if pj.kind == "pedestrian" else (pi, pj, True)
                if other.kind == "pedestrian":
                    continue
                walk = np.stack([ped.path_m[0], ped.path_m[-1]])
                lo, hi = boxes[j] if swap else boxes[i]
                if np.any(walk.max(axis=0) < lo) or np.any(walk.min(axis=0) > hi):
                    continue
                hit = _segment_crossing(other.path_m, walk)
                if hit is not None:
                    s_other, s_ped = hit
                    conflict_i[i, j], conflict_j[i, j] = (s_ped, s_other) if swap else (s_other, s_ped)
                continue
            shared = [lane for lane in pj.lane_ids if lane in offsets[i]]
            if shared:
                first = shared[0]
                k = pj.lane_ids.index(first)
                end = k
                while end + 1 < len(pj.lane_ids) and pj.lane_ids[end + 1] in offsets[i]:
                    end += 1
                follow_offset[i, j] = offsets[i][first] - offsets[j][first]
                shared_from[i, j] = offsets[j][first]
                shared_to[i, j] = (
                    pj.lane_offsets_m[end + 1]
                    if end + 1 < len(pj.lane_ids)
                    else (len(pj.path_m) - 1) * PATH_SPACING_M
                )
            for lane_a in junction_lanes[i]:
                hits = [
                    (lane_b, conflicts[(lane_a, lane_b)])
                    for lane_b in junction_lanes[j]
                    if (lane_a, lane_b) in conflicts
                ]
                if hits and lane_a not in offsets[j]:
                    lane_b, (sa, sb) = hits[0]
                    conflict_i[i, j] = offsets[i][lane_a] + sa
                    conflict_j[i, j] = offsets[j][lane_b] + sb
                    break
    return follow_offset, shared_from, shared_to, conflict_i, conflict_j


@dataclass(frozen=True)
class Tables:
    """Everything static about one scene's simulation: paths, styles and the sparse pair lists.

    Following pairs `(fi, fj)`: fi follows fj while fj is on their shared stretch. Conflict pairs
    `(ci, cj)` are directed (both orders of every conflicting pair): ci's stop point before the
    conflict, the conflict point on cj's path, where cj has cleared it. `rev[p]` is pair p reversed;
    `c_av[p]`: pair p is "agent ci gives way to the AV" for an AV-conflict partner ci, the pair a
    responsive agent decides by gap acceptance. `conflict_s_m[i, j]` is the conflict on i's path
    (nan where none) and `has_conflict` where both paths carry it.
    """

    n: int
    paths_m: NDArrayFloat  # (N, K, 2), padded with the last point
    normals: NDArrayFloat  # (N, K, 2)
    path_end_m: NDArrayFloat  # (N,)
    lateral_m: NDArrayFloat
    half_len_m: NDArrayFloat
    desired_mps: NDArrayFloat
    lookahead_s: NDArrayFloat  # (N,) approach windows, see `AgentPlan`
    held: NDArrayBool
    is_ped: NDArrayBool
    accel_max_mps2: NDArrayFloat
    headway_s: NDArrayFloat
    jam_gap_m: NDArrayFloat
    dyn_scale: NDArrayFloat
    fi: np.ndarray
    fj: np.ndarray
    f_offset_m: NDArrayFloat
    f_from_m: NDArrayFloat
    f_to_m: NDArrayFloat
    f_len_m: NDArrayFloat
    ci: np.ndarray
    cj: np.ndarray
    rev: np.ndarray
    c_stop_m: NDArrayFloat
    c_conflict_i_m: NDArrayFloat
    c_conflict_j_m: NDArrayFloat
    c_clear_m: NDArrayFloat
    c_av: NDArrayBool
    conflict_s_m: NDArrayFloat  # (N, N)
    has_conflict: NDArrayBool  # (N, N)
    av_conflict: NDArrayBool  # (N,)
    s0_m: NDArrayFloat
    v0_mps: NDArrayFloat


def padded_paths(paths_m: list[NDArrayFloat]) -> tuple[NDArrayFloat, NDArrayFloat, NDArrayFloat]:
    """Agents' (K_i, 2) paths as (N, K, 2) padded with each last point, their left normals, their ends."""
    lengths = np.array([len(p) for p in paths_m])
    first = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    # row i, column k reads point min(k, K_i - 1) of path i: the path, then its last point repeated
    index = first[:, None] + np.minimum(np.arange(lengths.max())[None, :], lengths[:, None] - 1)
    paths = np.concatenate(paths_m)[index]
    normals = geo.left_normals_joined(list(paths_m))[index]
    return paths, normals, (lengths - 1) * PATH_SPACING_M


def build_tables(
    plans: list[AgentPlan], network: RoadNetwork, rng: np.random.Generator, conflicts: dict | None = None
) -> Tables:
    """Tabulate a scene; draws each agent's acceleration and headway from `rng` (its driving style)."""
    n = len(plans)
    conflicts = lane_conflicts(network) if conflicts is None else conflicts
    follow_offset, shared_from, shared_to, conflict_i, conflict_j = _pair_tables(plans, conflicts)
    paths, normals, path_end_m = padded_paths([p.path_m for p in plans])
    length_m = np.array([KIND_LENGTH_M[p.kind] for p in plans])
    held = np.array([p.held for p in plans])
    is_ped = np.array([p.kind == "pedestrian" for p in plans])
    accel_max = np.where(is_ped, 1.0, rng.uniform(1.2, 2.0, n))
    headway_s = rng.uniform(1.0, 1.8, n)
    half_len = 0.5 * length_m
    fi, fj = np.nonzero(np.isfinite(follow_offset))
    has_conflict = np.isfinite(conflict_i) & np.isfinite(conflict_i.T)
    ci, cj = np.nonzero(has_conflict)
    index = np.full((n, n), -1)
    index[ci, cj] = np.arange(len(ci))
    av_conflict = has_conflict[0] & ~is_ped & ~held
    av_conflict[0] = False
    c_conflict_j = conflict_j[ci, cj]
    return Tables(
        n=n,
        paths_m=paths,
        normals=normals,
        path_end_m=path_end_m,
        lateral_m=np.array([p.lateral_m for p in plans]),
        half_len_m=half_len,
        desired_mps=np.array([p.desired_mps for p in plans]),
        lookahead_s=np.array([p.lookahead_s for p in plans], dtype=float),
        held=held,
        is_ped=is_ped,
        accel_max_mps2=accel_max,
        headway_s=headway_s,
        jam_gap_m=np.where(is_ped, 0.5, 2.0),
        dyn_scale=1.0 / (2.0 * np.sqrt(accel_max * BRAKE_MPS2)),
        fi=fi,
        fj=fj,
        f_offset_m=follow_offset[fi, fj],
        f_from_m=shared_from[fi, fj],
        f_to_m=shared_to[fi, fj],
        f_len_m=half_len[fi] + half_len[fj],
        ci=ci,
        cj=cj,
        rev=index[cj, ci],
        c_stop_m=conflict_i[ci, cj] - (half_len[ci] + 1.5),
        c_conflict_i_m=conflict_i[ci, cj],
        c_conflict_j_m=c_conflict_j,
        c_clear_m=c_conflict_j + half_len[cj] + 2.0,
        c_av=(cj == 0) & av_conflict[ci],
        conflict_s_m=conflict_i,
        has_conflict=has_conflict,
        av_conflict=av_conflict,
        s0_m=np.array([p.s0_m for p in plans], dtype=float),
        v0_mps=np.where(held, 0.0, np.array([p.speed0_mps for p in plans], dtype=float)),
    )


def positions(tables: Tables, s_m: NDArrayFloat, v_mps: NDArrayFloat) -> tuple[NDArrayFloat, ...]:
    """(xy (..., N, T, 2), heading (..., N, T), velocity (..., N, T, 2)) from arc lengths (..., N, T)."""
    k_max = tables.paths_m.shape[1]
    idx_f = s_m / PATH_SPACING_M
    i0 = np.minimum(np.floor(idx_f).astype(int), k_max - 2)
    frac = (idx_f - i0)[..., None]
    agent = np.arange(tables.n)[:, None]
    centre = tables.paths_m[agent, i0] * (1 - frac) + tables.paths_m[agent, i0 + 1] * frac
    normal = tables.normals[agent, i0] * (1 - frac) + tables.normals[agent, i0 + 1] * frac
    xy_m = centre + tables.lateral_m[:, None, None] * normal
    direction = tables.paths_m[agent, i0 + 1] - tables.paths_m[agent, i0]
    heading = np.arctan2(direction[..., 1], direction[..., 0])
    velocity = v_mps[..., None] * np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    return xy_m, heading, velocity


def poses(tables: Tables, s_m: NDArrayFloat, agents: NDArrayInt) -> tuple[NDArrayFloat, NDArrayFloat]:
    """(xy (..., A, T, 2), heading (..., A, T)) of `agents` (A,) from their arc lengths (..., A, T).

    `positions` for a subset of agents and without velocities (the same values, elementwise).
    """
    k_max = tables.paths_m.shape[1]
    idx_f = s_m / PATH_SPACING_M
    i0 = np.minimum(np.floor(idx_f).astype(int), k_max - 2)
    frac = (idx_f - i0)[..., None]
    agent = np.asarray(agents)[:, None]
    p0, p1 = tables.paths_m[agent, i0], tables.paths_m[agent, i0 + 1]
    normal = tables.normals[agent, i0] * (1 - frac) + tables.normals[agent, i0 + 1] * frac
    xy_m = p0 * (1 - frac) + p1 * frac + tables.lateral_m[agents][:, None, None] * normal
    direction = p1 - p0
    return xy_m, np.arctan2(direction[..., 1], direction[..., 0])
