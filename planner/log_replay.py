"""Reactive log replay of a real scenario: traffic that answers each AV candidate (rule "idm_log_replay").

In the style of nuPlan's IDM agents, but on each vehicle's own logged path instead of map lanes: a
traffic vehicle keeps its logged path and only its progress along it is simulated. Its speed is the
smaller of its logged speed and the IDM speed against its leader, so a vehicle never runs ahead of
its log; the leader is the nearest agent ahead on its path that *deviates from the log* (the AV
candidate, or a traffic vehicle already slowed by the reaction, closer than it was in the log). With
nothing deviating, every actor reproduces its logged future exactly. Actors it cannot model
(pedestrians, parked vehicles, short tracks) replay the log. The rules and parameters are in
docs/reactive_rules.md ("IDM log replay"); everything is numpy and vectorized over candidates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from planner.config import PlannerConfig
from planner.idm import idm_acceleration_mps2
from records.arrays import NDArrayBool, NDArrayFloat, NDArrayInt
from records.reactive import ReactiveTraffic
from records.scenario import CURRENT_STEP, N_FUTURE_STEPS, STEP_S, ActorType, Scenario

# Actor types that drive along a path and can follow a leader; the others replay the log.
REACTIVE_TYPES = frozenset({ActorType.VEHICLE, ActorType.BUS, ActorType.MOTORCYCLIST, ActorType.CYCLIST})


@dataclass(frozen=True)
class LogReplayParams:
    """Rules and IDM parameters of the reactive log replay (defaults: nuPlan's IDM agents where it has one).

    nuPlan's `idm_agents_observation.yaml`: target_velocity 10 m/s, min_gap_to_lead_agent 1.0 m,
    headway_time 1.5 s, accel_max 1.0 m/s^2, decel_max 2.0 m/s^2, exponent 4 (hard-coded in its
    IDMPolicy), acceleration clipped to [-decel_max, accel_max]. Here the desired speed comes from
    the log instead (`desired_speed_floor_mps`) and braking is clipped at `max_brake_mps2`.
    """

    min_gap_m: float = 1.0
    """IDM s0 [m]: bumper gap kept at standstill (nuPlan: 1.0)."""
    time_headway_s: float = 1.5
    """IDM T [s]: desired time gap to the leader (nuPlan: 1.5)."""
    max_accel_mps2: float = 1.0
    """IDM a [m/s^2]: acceleration scale of the model (nuPlan: 1.0)."""
    comfortable_decel_mps2: float = 2.0
    """IDM b [m/s^2]: comfortable deceleration in the dynamic gap term (nuPlan: 2.0)."""
    exponent: float = 4.0
    """IDM delta: free-road acceleration exponent (nuPlan: 4)."""
    max_brake_mps2: float = 8.0
    """Largest deceleration [m/s^2] a reacting vehicle may use (about 0.8 g, dry-road emergency braking;
    nuPlan clips at its decel_max of 2.0, which lets vehicles run into a hard-braking leader)."""
    desired_speed_floor_mps: float = 1.0
    """IDM v0 is the actor's highest logged speed (history and future), at least this [m/s]."""
    lateral_margin_m: float = 0.25
    """An agent is on a path when its box's lateral half extent plus the follower's half width plus
    this margin [m] covers its offset from the path (nuPlan: the path buffered by half the width)."""
    max_heading_diff_rad: float = 0.75 * np.pi
    """Agents heading more than this [rad] away from the path direction (oncoming) never lead."""
    lookahead_m: float = 60.0
    """Leaders farther than this bumper gap [m] are ignored; the path is extended this far straight
    along the last logged heading so leaders beyond the end of the log are still found."""
    deviation_tol_m: float = 0.5
    """A leader deviates when its gap is shorter than in the log by more than this [m]; a follower
    lags its log (and then reacts to every moving agent on its path) beyond this [m]."""
    moving_speed_mps: float = 0.5
    """Agents faster than this [m/s] are moving (a lagging follower reacts to them)."""
    min_future_steps: int = 10
    """Vehicles with fewer valid logged future steps replay the log (a path too short to follow)."""
    min_travel_m: float = 2.0
    """Vehicles whose logged future never moves this far [m] from their t = 49 position are parked
    (tracking jitter of parked cars reaches about 1 m) and replay the log."""

    def __post_init__(self) -> None:
        positive = ("time_headway_s", "max_accel_mps2", "comfortable_decel_mps2", "max_brake_mps2")
        for name in (*positive, "desired_speed_floor_mps", "exponent", "lookahead_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"LogReplayParams.{name} must be > 0, got {getattr(self, name)}")
        for name in ("min_gap_m", "lateral_margin_m", "deviation_tol_m", "moving_speed_mps", "min_travel_m"):
            if getattr(self, name) < 0:
                raise ValueError(f"LogReplayParams.{name} must be >= 0, got {getattr(self, name)}")
        if not 0 < self.max_heading_diff_rad <= np.pi:
            raise ValueError(f"max_heading_diff_rad must lie in (0, pi], got {self.max_heading_diff_rad}")
        if self.min_future_steps < 2:
            raise ValueError(f"min_future_steps must be >= 2, got {self.min_future_steps}")


@dataclass(frozen=True)
class LogReplayResult:
    """The reactive traffic plus what explains it: which actors reacted and how far each lags its log."""

    traffic: ReactiveTraffic
    reactive: NDArrayBool  # (A,) the actor follows IDM on its path (else it replays the log)
    lag_m: NDArrayFloat  # (C, A, F) arc length behind the logged position (0 for log-replay actors)


@dataclass(frozen=True)
class _Path:
    """A logged path: its t = 49 state, its valid future states (deduplicated), a straight extension."""

    arc_m: NDArrayFloat  # (K,) strictly increasing arc length of the knots
    xy_m: NDArrayFloat  # (K, 2)
    heading_rad: NDArrayFloat  # (K,) logged heading, unwrapped along the knots
    s_log_m: NDArrayFloat  # (61,) logged arc position at t = 49 + m, m = 0..60 (held after the log ends)


def idm_log_replay(
    scenario: Scenario,
    av_xy_m: npt.ArrayLike,
    av_heading_rad: npt.ArrayLike,
    params: LogReplayParams = LogReplayParams(),
    config: PlannerConfig | None = None,
) -> ReactiveTraffic:
    """Every traffic actor's future (C, A, 60) under each AV candidate (C, 60, 2), by IDM log replay.

    `config` gives the box sizes (`PlannerConfig.av_footprint_m`, `footprints_m`; default PlannerConfig()).
    """
    return log_replay_rollout(scenario, av_xy_m, av_heading_rad, params, config).traffic


def reactive_actors(scenario: Scenario, params: LogReplayParams = LogReplayParams()) -> NDArrayBool:
    """(A,) traffic actors that follow IDM: a driving type, present at t = 49, enough future, moving."""
    types = scenario.actor_type[1:]
    driving = np.isin(types, [int(t) for t in REACTIVE_TYPES])
    present = scenario.history_valid[1:, CURRENT_STEP]
    valid = scenario.future_valid[1:]
    enough = valid.sum(axis=1) >= params.min_future_steps
    start = scenario.history_xy_m[1:, CURRENT_STEP]
    reach = np.where(valid, np.linalg.norm(scenario.future_xy_m[1:] - start[:, None], axis=-1), 0.0)
    moving = reach.max(axis=1, initial=0.0) >= params.min_travel_m
    out: NDArrayBool = driving & present & enough & moving
    return out


def log_replay_rollout(
    scenario: Scenario,
    av_xy_m: npt.ArrayLike,
    av_heading_rad: npt.ArrayLike,
    params: LogReplayParams = LogReplayParams(),
    config: PlannerConfig | None = None,
) -> LogReplayResult:
    """`idm_log_replay` with the reactive-actor mask and the per-step lag behind the log."""
    config = PlannerConfig() if config is None else config
    av_xy = np.asarray(av_xy_m, dtype=np.float64)
    av_heading = np.asarray(av_heading_rad, dtype=np.float64)
    n_future = N_FUTURE_STEPS
    if av_xy.ndim != 3 or av_xy.shape[1:] != (n_future, 2) or av_heading.shape != av_xy.shape[:2]:
        raise ValueError(
            f"scenario {scenario.scenario_id}: AV candidates need xy (C, {n_future}, 2) and heading "
            f"(C, {n_future}); got {av_xy.shape} and {av_heading.shape}"
        )
    if not (np.isfinite(av_xy).all() and np.isfinite(av_heading).all()):
        raise ValueError(f"scenario {scenario.scenario_id}: AV candidates hold non-finite values")
    n_cand, n_traffic = av_xy.shape[0], scenario.n_traffic
    reactive = reactive_actors(scenario, params)
    valid = np.broadcast_to(scenario.future_valid[1:], (n_cand, n_traffic, n_future)).copy()
    xy = np.broadcast_to(
        np.where(scenario.future_valid[1:, :, None], scenario.future_xy_m[1:], 0.0),
        (n_cand, n_traffic, n_future, 2),
    ).copy()
    heading = np.broadcast_to(
        np.where(scenario.future_valid[1:], scenario.future_heading_rad[1:], 0.0),
        (n_cand, n_traffic, n_future),
    ).copy()
    lag_out = np.zeros((n_cand, n_traffic, n_future))
    followers = np.flatnonzero(reactive)
    if followers.size and n_cand:
        paths = [_logged_path(scenario, 1 + int(a), params.lookahead_m) for a in followers]
        lag, s = _simulate(scenario, av_xy, av_heading, followers, paths, config, params)
        for k, (a, path) in enumerate(zip(followers, paths, strict=True)):
            lag_out[:, a] = lag[:, k, 1:]
            moved = lag[:, k, 1:] > 0
            if moved.any():
                s_moved = s[:, k, 1:][moved]
                xy[:, a][moved] = np.stack(
                    [
                        np.interp(s_moved, path.arc_m, path.xy_m[:, 0]),
                        np.interp(s_moved, path.arc_m, path.xy_m[:, 1]),
                    ],
                    axis=-1,
                )
                heading[:, a][moved] = _wrap(np.interp(s_moved, path.arc_m, path.heading_rad))
        keep = valid[..., None]
        xy = np.where(keep, xy, 0.0)
        heading = np.where(valid, heading, 0.0)
    traffic = ReactiveTraffic(rule="idm_log_replay", xy_m=xy, heading_rad=heading, valid=valid)
    return LogReplayResult(traffic=traffic, reactive=reactive, lag_m=lag_out)


def _wrap(angle_rad: NDArrayFloat) -> NDArrayFloat:
    wrapped: NDArrayFloat = np.arctan2(np.sin(angle_rad), np.cos(angle_rad))
    return wrapped


def _logged_path(scenario: Scenario, agent: int, extension_m: float) -> _Path:
    """The logged path of `agent` from its t = 49 state; interior gaps of the log interpolated in time."""
    valid = scenario.future_valid[agent]
    points = np.concatenate([scenario.history_xy_m[agent, CURRENT_STEP][None], scenario.future_xy_m[agent]])
    headings = np.concatenate(
        [[scenario.history_heading_rad[agent, CURRENT_STEP]], scenario.future_heading_rad[agent]]
    )
    steps = np.concatenate([[0], 1 + np.flatnonzero(valid)])  # time index m of each logged state
    pts, hdg = points[steps], np.unwrap(headings[steps])
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    arc_all = np.concatenate([[0.0], np.cumsum(seg)])
    keep = np.concatenate([[True], seg > 1e-9])  # drop repeated positions: arc must strictly increase
    arc, knots, knot_heading = arc_all[keep], pts[keep], hdg[keep]
    end_dir = np.array([np.cos(hdg[-1]), np.sin(hdg[-1])])
    arc = np.append(arc, arc[-1] + extension_m)
    knots = np.concatenate([knots, (knots[-1] + extension_m * end_dir)[None]])
    knot_heading = np.append(knot_heading, hdg[-1])
    # Arc position per time m = 0..60: exact at logged states, linear in time across gaps, held after.
    s_log = np.interp(np.arange(N_FUTURE_STEPS + 1), steps, arc_all)
    s_log[steps] = arc_all
    return _Path(arc_m=arc, xy_m=knots, heading_rad=knot_heading, s_log_m=s_log)


@dataclass(frozen=True)
class _Projection:
    """Points projected onto a path: arc position, signed lateral offset, path tangent there."""

    s_m: NDArrayFloat
    d_m: NDArrayFloat
    cos: NDArrayFloat
    sin: NDArrayFloat


# Projection of points certainly farther than the reach from a path: never on it, never ahead.
_FAR_S_M, _FAR_D_M = -1e9, 1e9


def _project(path: _Path, points_m: NDArrayFloat, reach_m: float, chunk: int = 4096) -> _Projection:
    """Nearest-segment projection of points (N, 2) onto the path polyline (ties: the first segment).

    Points outside the path's bounding box grown by `reach_m` are skipped: they read s = -1e9,
    d = 1e9 (a point that far from every segment can be neither on the path nor ahead on it).
    """
    a, b = path.xy_m[:-1], path.xy_m[1:]
    seg = b - a
    seg_len = np.linalg.norm(seg, axis=1)
    unit = seg / seg_len[:, None]
    low, high = path.xy_m.min(axis=0) - reach_m, path.xy_m.max(axis=0) + reach_m
    near = np.flatnonzero(np.all((points_m >= low) & (points_m <= high), axis=1))
    n = points_m.shape[0]
    s, d = np.full(n, _FAR_S_M), np.full(n, _FAR_D_M)
    c, sn = np.ones(n), np.zeros(n)
    for start in range(0, near.size, chunk):
        index = near[start : start + chunk]
        p = points_m[index]
        rel_x = p[:, None, 0] - a[None, :, 0]
        rel_y = p[:, None, 1] - a[None, :, 1]
        along = np.clip(rel_x * unit[:, 0] + rel_y * unit[:, 1], 0.0, seg_len)
        across = rel_x * unit[:, 1] * -1.0 + rel_y * unit[:, 0]
        dist2 = (rel_x - along * unit[:, 0]) ** 2 + (rel_y - along * unit[:, 1]) ** 2
        best = np.argmin(dist2, axis=1)
        rows = np.arange(p.shape[0])
        s[index] = path.arc_m[best] + along[rows, best]
        d[index] = across[rows, best]
        c[index] = unit[best, 0]
        sn[index] = unit[best, 1]
    return _Projection(s, d, c, sn)


def _finite_velocity(points: NDArrayFloat, valid: NDArrayBool, start_velocity: NDArrayFloat) -> NDArrayFloat:
    """(..., 61, 2) velocities of positions (..., 61, 2).

    The observed velocity at m = 0, then backward differences where both states are valid, else 0.
    """
    vel = np.zeros(points.shape)
    vel[..., 0, :] = start_velocity
    both = valid[..., 1:] & valid[..., :-1]
    vel[..., 1:, :] = np.where(both[..., None], np.diff(points, axis=-2) / STEP_S, 0.0)
    return vel


@dataclass(frozen=True)
class _Seen:
    """Agents j as seen from follower paths i at one step; every field broadcasts to (C, R, J)."""

    s_m: NDArrayFloat  # arc position of j's center projected on i's path
    d_m: NDArrayFloat  # signed lateral offset from i's path
    cos: NDArrayFloat  # i's path tangent at the projection
    sin: NDArrayFloat
    heading_rad: NDArrayFloat  # j's heading
    vel_x: NDArrayFloat  # j's velocity
    vel_y: NDArrayFloat
    valid: NDArrayBool  # j's box exists (and j is not i)


def _concat(parts: list[_Seen]) -> _Seen:
    """Join groups of agents along the agent axis J (broadcasting each field first)."""
    fields = _Seen.__dataclass_fields__
    out = {}
    for name in fields:
        arrays = [np.asarray(getattr(p, name)) for p in parts]
        lead = np.broadcast_shapes(*(a.shape[:-1] for a in arrays))
        joined = np.empty(lead + (sum(a.shape[-1] for a in arrays),), dtype=np.result_type(*arrays))
        start = 0
        for a in arrays:  # slice assignment broadcasts each part (cheaper than broadcast_to + concatenate)
            joined[..., start : start + a.shape[-1]] = a
            start += a.shape[-1]
        out[name] = joined
    return _Seen(**out)


def _gaps(
    seen: _Seen,
    half_length_j: NDArrayFloat,
    half_width_j: NDArrayFloat,
    s_i: NDArrayFloat,
    half_length_i: NDArrayFloat,
    reach_i: NDArrayFloat,
    cos_max: float,
) -> tuple[NDArrayFloat, NDArrayBool]:
    """Bumper gap along i's path (C, R, J) and whether j is on i's path ahead of i (heading not oncoming).

    j's box is projected on i's path direction: half extents |cos| l + |sin| w along it, |sin| l +
    |cos| w across it; j is on the path when its offset is within its own across extent plus
    `reach_i` (i's half width plus the margin).
    """
    cos_rel = np.cos(seen.heading_rad) * seen.cos + np.sin(seen.heading_rad) * seen.sin
    sin_rel = np.sin(seen.heading_rad) * seen.cos - np.cos(seen.heading_rad) * seen.sin
    along = half_length_j * np.abs(cos_rel) + half_width_j * np.abs(sin_rel)
    across = half_length_j * np.abs(sin_rel) + half_width_j * np.abs(cos_rel)
    gap: NDArrayFloat = seen.s_m - s_i - half_length_i - along
    ahead: NDArrayBool = (
        seen.valid & (seen.s_m > s_i) & (np.abs(seen.d_m) <= across + reach_i) & (cos_rel >= cos_max)
    )
    return gap, ahead


@dataclass(frozen=True)
class _Knots:
    """The reactive vehicles' knots projected on every follower path, padded to K knots: (R_i, R_j, K)."""

    arc_m: list[NDArrayFloat]  # per j, its own knot arcs (unpadded)
    heading_rad: list[NDArrayFloat]  # per j, its own knot headings
    s_m: NDArrayFloat
    d_m: NDArrayFloat
    cos: NDArrayFloat
    sin: NDArrayFloat

    def at(
        self, s_j: NDArrayFloat
    ) -> tuple[NDArrayFloat, NDArrayFloat, NDArrayFloat, NDArrayFloat, NDArrayFloat]:
        """s, d, cos, sin (B, R_i, R_j) and own heading (B, R_j) of vehicles j at arc positions s_j (B, R_j).

        A vehicle lies on its own polyline, so its projection is interpolated linearly between the
        projections of the two knots around it (exact at a knot).
        """
        n_b, n_j = s_j.shape
        index = np.empty((n_b, n_j), dtype=np.int64)
        frac = np.empty((n_b, n_j))
        heading = np.empty((n_b, n_j))
        for j, (arc, hdg) in enumerate(zip(self.arc_m, self.heading_rad, strict=True)):
            k = np.clip(np.searchsorted(arc, s_j[:, j], side="right") - 1, 0, len(arc) - 2)
            f = (s_j[:, j] - arc[k]) / (arc[k + 1] - arc[k])
            index[:, j], frac[:, j] = k, f
            heading[:, j] = (1.0 - f) * hdg[k] + f * hdg[k + 1]
        rows = np.arange(self.s_m.shape[0])[None, :, None]
        cols = np.arange(n_j)[None, None, :]
        k0, k1, f3 = index[:, None, :], index[:, None, :] + 1, frac[:, None, :]

        def lerp(table: NDArrayFloat) -> NDArrayFloat:
            out: NDArrayFloat = (1.0 - f3) * table[rows, cols, k0] + f3 * table[rows, cols, k1]
            return out

        c, sn = lerp(self.cos), lerp(self.sin)
        norm = np.hypot(c, sn)
        return lerp(self.s_m), lerp(self.d_m), c / norm, sn / norm, heading


def _pick(nearest: NDArrayInt, values: NDArrayFloat) -> NDArrayFloat:
    """Pick values (broadcast to (C, R, J)) at the agent index nearest (C, R, 1): (C, R)."""
    full = np.broadcast_to(values, nearest.shape[:2] + (np.shape(values)[-1],))
    picked: NDArrayFloat = np.take_along_axis(full, nearest, axis=2)[..., 0]
    return picked


def _stack_projection(projs: list[_Projection], shape: tuple[int, ...]) -> tuple[NDArrayFloat, ...]:
    """s, d, cos, sin of per-follower projections stacked to (R, *shape)."""
    return tuple(
        np.stack([getattr(p, f).reshape(shape) for p in projs]) for f in ("s_m", "d_m", "cos", "sin")
    )


def _simulate(
    scenario: Scenario,
    av_xy: NDArrayFloat,
    av_heading: NDArrayFloat,
    followers: NDArrayInt,
    paths: list[_Path],
    config: PlannerConfig,
    params: LogReplayParams,
) -> tuple[NDArrayFloat, NDArrayFloat]:
    """Lag behind the log and arc position (C, R, 61) of the R reactive vehicles at t = 49 + m.

    Synchronous steps: every vehicle moves from m to m + 1 against the states of all agents at m.
    Agent axis J: 0 the AV, 1..Q the log-replay actors, Q+1..Q+R the reactive vehicles.
    """
    n_cand, n_react = av_xy.shape[0], len(followers)
    n_time = N_FUTURE_STEPS + 1
    replay = np.setdiff1d(np.arange(scenario.n_traffic), followers)
    n_replay = len(replay)
    length_m, width_m = config.actor_dims_m(scenario.actor_type[1:])
    av_length, av_width = config.av_footprint_m
    half_length_j = 0.5 * np.concatenate([[av_length], length_m[replay], length_m[followers]])
    half_width_j = 0.5 * np.concatenate([[av_width], width_m[replay], width_m[followers]])
    # States at m = 0..60 of the AV candidates (C, 61), and the logged AV plus log-replay actors (1+Q, 61).
    cand_xy = np.concatenate(
        [np.broadcast_to(scenario.history_xy_m[0, CURRENT_STEP], (n_cand, 1, 2)), av_xy], 1
    )
    cand_h = np.concatenate(
        [np.full((n_cand, 1), scenario.history_heading_rad[0, CURRENT_STEP]), av_heading], 1
    )
    cand_v = _finite_velocity(
        cand_xy, np.ones((n_cand, n_time), dtype=bool), scenario.history_velocity_mps[0, CURRENT_STEP]
    )
    agents = np.concatenate([[0], 1 + replay])
    log_xy = np.concatenate(
        [scenario.history_xy_m[agents, CURRENT_STEP, None], scenario.future_xy_m[agents]], 1
    )
    log_h = np.concatenate(
        [scenario.history_heading_rad[agents, CURRENT_STEP, None], scenario.future_heading_rad[agents]], 1
    )
    log_valid = np.concatenate(
        [scenario.history_valid[agents, CURRENT_STEP, None], scenario.future_valid[agents]], 1
    )
    log_v = _finite_velocity(log_xy, log_valid, scenario.history_velocity_mps[agents, CURRENT_STEP])
    # Everything projected on every follower path once.
    n_knots = max(len(p.arc_m) for p in paths)
    knot_xy = np.stack([np.pad(p.xy_m, ((0, n_knots - len(p.arc_m)), (0, 0)), mode="edge") for p in paths])
    # Reach: the widest path corridor (largest box diagonal + follower half width + margin), plus the
    # longest logged knot spacing, so both knots around any reactive vehicle on a path are projected.
    spacing = max(float(np.diff(p.arc_m[:-1]).max(initial=0.0)) for p in paths)
    reach = float(
        np.hypot(half_length_j, half_width_j).max() + 0.5 * width_m.max() + params.lateral_margin_m + spacing
    )
    cand_s, cand_d, cand_c, cand_sn = _stack_projection(
        [_project(p, cand_xy.reshape(-1, 2), reach) for p in paths], (n_cand, n_time)
    )
    log_s, log_d, log_c, log_sn = _stack_projection(
        [_project(p, log_xy.reshape(-1, 2), reach) for p in paths], (1 + n_replay, n_time)
    )
    knots = _Knots(
        [p.arc_m for p in paths],
        [p.heading_rad for p in paths],
        *_stack_projection([_project(p, knot_xy.reshape(-1, 2), reach) for p in paths], (n_react, n_knots)),
    )
    follower_agents = 1 + followers
    react_valid = np.concatenate(
        [scenario.history_valid[follower_agents, CURRENT_STEP, None], scenario.future_valid[follower_agents]],
        1,
    )
    s_log = np.stack([p.s_log_m for p in paths])  # (R, 61)
    observed_speed = np.where(
        scenario.history_valid[follower_agents],
        np.linalg.norm(scenario.history_velocity_mps[follower_agents], axis=-1),
        0.0,
    ).max(axis=1)
    v0 = np.maximum(
        params.desired_speed_floor_mps, np.maximum(observed_speed, np.diff(s_log, axis=1).max(1) / STEP_S)
    )
    not_self = np.ones((1, n_react, n_react), dtype=bool)
    not_self[0, np.arange(n_react), np.arange(n_react)] = False
    hl_i = (0.5 * length_m[followers])[None, :, None]
    reach_i = (0.5 * width_m[followers])[None, :, None] + params.lateral_margin_m
    cos_max = float(np.cos(params.max_heading_diff_rad))
    tracked = np.r_[0, 1 + n_replay + np.arange(n_react)]  # agents that can deviate: the AV, reactive ones

    # The AV and the reactive vehicles where the log had them, seen from the follower's logged
    # position, at every m at once (rows m of the leading axis; nothing here depends on the rollout).
    l_s, l_d, l_c, l_sn, l_h = knots.at(s_log.T)
    logged = _concat(
        [
            _Seen(
                log_s[:, 0, :].T[:, :, None],
                log_d[:, 0, :].T[:, :, None],
                log_c[:, 0, :].T[:, :, None],
                log_sn[:, 0, :].T[:, :, None],
                log_h[0][:, None, None],
                np.zeros((1, 1, 1)),
                np.zeros((1, 1, 1)),
                log_valid[0][:, None, None],
            ),
            _Seen(
                l_s,
                l_d,
                l_c,
                l_sn,
                l_h[:, None],
                np.zeros((1, 1, 1)),
                np.zeros((1, 1, 1)),
                react_valid.T[:, None, :] & not_self,
            ),
        ]
    )
    gap_log_all, was_ahead_all = _gaps(
        logged,
        half_length_j[tracked],
        half_width_j[tracked],
        s_log.T[:, :, None],
        hl_i,
        reach_i,
        cos_max,
    )  # (61, R, 1 + R)
    lag = np.zeros((n_cand, n_react, n_time))
    s = np.broadcast_to(s_log, (n_cand, n_react, n_time)).copy()
    speed = np.broadcast_to(
        np.linalg.norm(scenario.history_velocity_mps[follower_agents, CURRENT_STEP], axis=-1),
        (n_cand, n_react),
    ).copy()
    for m in range(N_FUTURE_STEPS):
        r_s, r_d, r_c, r_sn, r_h = knots.at(s[:, :, m])
        now = _concat(
            [
                _Seen(
                    cand_s[:, :, m].T[..., None],
                    cand_d[:, :, m].T[..., None],
                    cand_c[:, :, m].T[..., None],
                    cand_sn[:, :, m].T[..., None],
                    cand_h[:, None, m, None],
                    cand_v[:, None, m, 0, None],
                    cand_v[:, None, m, 1, None],
                    np.ones((1, 1, 1), dtype=bool),
                ),
                _Seen(
                    log_s[None, :, 1:, m],
                    log_d[None, :, 1:, m],
                    log_c[None, :, 1:, m],
                    log_sn[None, :, 1:, m],
                    log_h[None, None, 1:, m],
                    log_v[None, None, 1:, m, 0],
                    log_v[None, None, 1:, m, 1],
                    log_valid[None, None, 1:, m],
                ),
                _Seen(
                    r_s,
                    r_d,
                    r_c,
                    r_sn,
                    r_h[:, None],
                    (speed * np.cos(r_h))[:, None],
                    (speed * np.sin(r_h))[:, None],
                    react_valid[None, None, :, m] & not_self,
                ),
            ]
        )
        s_i = s[:, :, m, None]
        gap, ahead = _gaps(now, half_length_j, half_width_j, s_i, hl_i, reach_i, cos_max)
        ahead &= gap <= params.lookahead_m
        gap_log, was_ahead = gap_log_all[m : m + 1], was_ahead_all[m : m + 1]
        deviates = np.zeros(ahead.shape, dtype=bool)
        deviates[..., tracked] = ahead[..., tracked] & (
            ~was_ahead | (gap[..., tracked] < gap_log - params.deviation_tol_m)
        )
        moving = np.hypot(now.vel_x, now.vel_y) > params.moving_speed_mps
        counts = deviates | ((lag[:, :, m, None] > params.deviation_tol_m) & moving)
        # The leader is the nearest agent ahead; it shields those beyond it, and binds only if it counts.
        masked = np.where(ahead, gap, np.inf)
        nearest = np.argmin(masked, axis=2)[..., None]
        lead_gap = np.where(
            np.take_along_axis(counts, nearest, axis=2)[..., 0],
            np.take_along_axis(masked, nearest, axis=2)[..., 0],
            np.inf,
        )

        lead_speed = np.maximum(
            0.0,
            _pick(nearest, now.vel_x) * _pick(nearest, now.cos)
            + _pick(nearest, now.vel_y) * _pick(nearest, now.sin),
        )
        accel = idm_acceleration_mps2(
            speed,
            v0,
            lead_gap,
            lead_speed,
            min_gap_m=params.min_gap_m,
            time_headway_s=params.time_headway_s,
            max_accel_mps2=params.max_accel_mps2,
            comfortable_decel_mps2=params.comfortable_decel_mps2,
            exponent=params.exponent,
        )
        idm_step = np.maximum(0.0, speed + STEP_S * np.maximum(accel, -params.max_brake_mps2)) * STEP_S
        log_step = s_log[:, m + 1] - s_log[:, m]
        step = np.where(np.isfinite(lead_gap), np.minimum(log_step, idm_step), log_step)
        lag[:, :, m + 1] = lag[:, :, m] + (log_step - step)
        s[:, :, m + 1] = s_log[:, m + 1] - lag[:, :, m + 1]
        speed = step / STEP_S
    return lag, s
