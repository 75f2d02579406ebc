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


def _project(path: _Path, points_m: NDArrayFloat, reach_m: float, chunk: int = 512) -> _Projection:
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
        dist2 = (rel_x - along * unit[:, 0]) ** 2 + (rel_y - along * unit[:, 1]) ** 2
        best = np.argmin(dist2, axis=1)
        rows = np.arange(p.shape[0])
        s[index] = path.arc_m[best] + along[rows, best]
        d[index] = rel_x[rows, best] * unit[best, 1] * -1.0 + rel_y[rows, best] * unit[best, 0]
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
    """Agents j as seen from follower paths i; every field broadcasts to (..., R, J)."""

    s_m: NDArrayFloat  # arc position of j's center projected on i's path
    d_m: NDArrayFloat  # signed lateral offset from i's path
    cos: NDArrayFloat  # i's path tangent at the projection
    sin: NDArrayFloat
    cos_h: NDArrayFloat  # j's heading direction
    sin_h: NDArrayFloat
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


@dataclass(frozen=True)
class _Bodies:
    """Box sizes of the agents j (J,) and corridors of the followers i (1, R, 1) that decide who leads."""

    half_length_j: NDArrayFloat
    half_width_j: NDArrayFloat
    half_length_i: NDArrayFloat
    reach_i: NDArrayFloat  # i's half width plus the lateral margin
    cos_max: float  # cosine of the largest heading difference of a leader


def _extent(seen: _Seen, bodies: _Bodies, columns: slice | NDArrayInt) -> tuple[NDArrayFloat, NDArrayBool]:
    """Half extent of j along i's path, and whether j may lead i wherever i is (the rest of "ahead").

    j's box is projected on i's path direction: half extents |cos| l + |sin| w along it, |sin| l +
    |cos| w across it; j may lead when its box exists, its offset is within its own across extent
    plus i's reach and its heading is not oncoming. `columns` picks j's box sizes.
    """
    half_length, half_width = bodies.half_length_j[columns], bodies.half_width_j[columns]
    cos_rel = seen.cos_h * seen.cos + seen.sin_h * seen.sin
    sin_rel = seen.sin_h * seen.cos - seen.cos_h * seen.sin
    abs_cos, abs_sin = np.abs(cos_rel), np.abs(sin_rel)
    along: NDArrayFloat = half_length * abs_cos + half_width * abs_sin
    across = half_length * abs_sin + half_width * abs_cos
    fits: NDArrayBool = (
        seen.valid & (np.abs(seen.d_m) <= across + bodies.reach_i) & (cos_rel >= bodies.cos_max)
    )
    return along, fits


def _gap_ahead(
    s_j: NDArrayFloat, along: NDArrayFloat, fits: NDArrayBool, s_i: NDArrayFloat, bodies: _Bodies
) -> tuple[NDArrayFloat, NDArrayBool]:
    """Bumper gap along i's path and whether j is on i's path ahead of i (at any distance)."""
    gap: NDArrayFloat = s_j - s_i - bodies.half_length_i - along
    ahead: NDArrayBool = fits & (s_j > s_i)
    return gap, ahead


@dataclass(frozen=True)
class _Steps:
    """Every agent j seen from every follower path i at every step m: fields (61, C, R, J).

    The AV and log-replay columns do not depend on the rollout and are filled for all steps at
    once; the reactive columns (the last R) are filled step by step as the rollout reaches them.
    """

    s_m: NDArrayFloat
    along_m: NDArrayFloat  # j's half extent along i's path
    fits: NDArrayBool  # j may lead i (see `_extent`)
    moving: NDArrayBool  # j is faster than the moving speed
    speed_along_mps: NDArrayFloat  # j's velocity along i's path

    @classmethod
    def empty(cls, shape: tuple[int, int, int, int]) -> _Steps:
        """Tables of shape (61, C, R, J) where no agent fits until filled."""
        return cls(*(np.zeros(shape, dtype=d) for d in (float, float, bool, bool, float)))

    def put(
        self, m: int | slice, columns: slice, seen: _Seen, bodies: _Bodies, moving_speed_mps: float
    ) -> None:
        """Fill steps m of the agent columns `columns` with `seen` (computed at its own, smaller shape)."""
        along, fits = _extent(seen, bodies, columns)
        where = (m, Ellipsis, columns)
        self.s_m[where] = seen.s_m
        self.along_m[where] = along
        self.fits[where] = fits
        self.moving[where] = np.hypot(seen.vel_x, seen.vel_y) > moving_speed_mps
        self.speed_along_mps[where] = seen.vel_x * seen.cos + seen.vel_y * seen.sin


@dataclass(frozen=True)
class _Knots:
    """The reactive vehicles' knots with their projections on every follower path, padded to K knots."""

    arc_m: NDArrayFloat  # (R_j, K) each vehicle's knot arcs, padded with +inf
    last: NDArrayInt  # (R_j,) index of its last segment
    table: NDArrayFloat  # (R_j, K, 2 + 4 R_i) per knot: arc, heading, then s, d, cos, sin on each path i

    @classmethod
    def of(cls, paths: list[_Path], projected: tuple[NDArrayFloat, ...]) -> _Knots:
        """Knots of the paths; `projected` holds s, d, cos, sin (R_i, R_j, K) of the padded knots."""
        n_paths, n_knots = len(paths), projected[0].shape[-1]
        arc = _pad_stack([p.arc_m for p in paths], np.inf)
        heading = _pad_stack([p.heading_rad for p in paths])
        on_paths = np.stack(projected, axis=-1).transpose(1, 2, 0, 3).reshape(n_paths, n_knots, 4 * n_paths)
        table = np.concatenate([arc[..., None], heading[..., None], on_paths], axis=-1)
        return cls(arc, np.array([len(p.arc_m) - 2 for p in paths]), table)

    def at(
        self, s_j: NDArrayFloat
    ) -> tuple[NDArrayFloat, NDArrayFloat, NDArrayFloat, NDArrayFloat, NDArrayFloat]:
        """s, d, cos, sin (B, R_i, R_j) and own heading (B, R_j) of vehicles j at arc positions s_j (B, R_j).

        A vehicle lies on its own polyline, so its heading and projections are interpolated linearly
        between those of the two knots around it (exact at a knot). The knot below s_j is the one
        before the first knot beyond it (`searchsorted` on all rows at once; the +inf padding is beyond).
        """
        n_b, n_j = s_j.shape
        beyond = np.argmax(self.arc_m > s_j[..., None], axis=-1)
        k0 = np.minimum(np.maximum(beyond - 1, 0), self.last)
        j = np.arange(n_j)
        knot0, knot1 = self.table[j, k0], self.table[j, k0 + 1]  # (B, R_j, 2 + 4 R_i)
        f = ((s_j - knot0[..., 0]) / (knot1[..., 0] - knot0[..., 0]))[..., None]
        lerp = (1.0 - f) * knot0[..., 1:] + f * knot1[..., 1:]
        on_paths = lerp[..., 1:].reshape(n_b, n_j, n_j, 4).transpose(0, 2, 1, 3)  # (B, R_i, R_j, 4)
        c, sn = on_paths[..., 2], on_paths[..., 3]
        norm = np.hypot(c, sn)
        return on_paths[..., 0], on_paths[..., 1], c / norm, sn / norm, lerp[..., 0]


def _pad_stack(rows: list[NDArrayFloat], fill: float | None = None) -> NDArrayFloat:
    """Arrays of different lengths stacked, padded to the longest with `fill` (None: their last row)."""
    out = np.empty((len(rows), max(len(r) for r in rows), *rows[0].shape[1:]))
    for k, row in enumerate(rows):
        out[k, : len(row)] = row
        out[k, len(row) :] = row[-1] if fill is None else fill
    return out


def _project_on_paths(
    paths: list[_Path], point_sets: list[NDArrayFloat], reach_m: float
) -> list[tuple[NDArrayFloat, ...]]:
    """s, d, cos, sin (R, *shape) of each set of points (*shape, 2) projected on every path.

    The sets are projected together (one `_project` call per path) and split afterwards.
    """
    shapes = [points.shape[:-1] for points in point_sets]
    sizes = [int(np.prod(shape)) for shape in shapes]
    flat = np.concatenate([points.reshape(-1, 2) for points in point_sets])
    projs = [_project(path, flat, reach_m) for path in paths]
    stacked = [np.stack([getattr(p, f) for p in projs]) for f in ("s_m", "d_m", "cos", "sin")]
    bounds = np.cumsum([0, *sizes])
    return [
        tuple(field[:, lo:hi].reshape((len(paths), *shape)) for field in stacked)
        for lo, hi, shape in zip(bounds[:-1], bounds[1:], shapes, strict=True)
    ]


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
    knot_xy = _pad_stack([p.xy_m for p in paths])
    # Reach: the widest path corridor (largest box diagonal + follower half width + margin), plus the
    # longest logged knot spacing, so both knots around any reactive vehicle on a path are projected.
    spacing = max(float(np.diff(p.arc_m[:-1]).max(initial=0.0)) for p in paths)
    reach = float(
        np.hypot(half_length_j, half_width_j).max() + 0.5 * width_m.max() + params.lateral_margin_m + spacing
    )
    (cand_s, cand_d, cand_c, cand_sn), (log_s, log_d, log_c, log_sn), knot_projected = _project_on_paths(
        paths, [cand_xy, log_xy, knot_xy], reach
    )
    knots = _Knots.of(paths, knot_projected)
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
    not_self = ~np.eye(n_react, dtype=bool)
    react_seen = react_valid.T[:, None, :] & not_self  # (61, R_i, R_j): j's box exists and j is not i
    bodies = _Bodies(
        half_length_j,
        half_width_j,
        (0.5 * length_m[followers])[None, :, None],
        (0.5 * width_m[followers])[None, :, None] + params.lateral_margin_m,
        float(np.cos(params.max_heading_diff_rad)),
    )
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
                np.cos(log_h[0])[:, None, None],
                np.sin(log_h[0])[:, None, None],
                np.zeros((1, 1, 1)),
                np.zeros((1, 1, 1)),
                log_valid[0][:, None, None],
            ),
            _Seen(
                l_s,
                l_d,
                l_c,
                l_sn,
                np.cos(l_h)[:, None],
                np.sin(l_h)[:, None],
                np.zeros((1, 1, 1)),
                np.zeros((1, 1, 1)),
                react_seen,
            ),
        ]
    )
    along_log, fits_log = _extent(logged, bodies, tracked)
    gap_log, was_ahead = _gap_ahead(logged.s_m, along_log, fits_log, s_log.T[:, :, None], bodies)
    # Agents j that deviate as i's leader at step m: gap below `closer`, or ahead though not in the log.
    n_agents = 1 + n_replay + n_react
    closer = np.full((n_time, 1, n_react, n_agents), -np.inf)
    closer[..., tracked] = (gap_log - params.deviation_tol_m)[:, None]
    unseen = np.zeros((n_time, 1, n_react, n_agents), dtype=bool)
    unseen[..., tracked] = ~was_ahead[:, None]
    # The AV candidates and the log-replay actors at every m: they do not react.
    steps = _Steps.empty((n_time, n_cand, n_react, n_agents))
    av = _Seen(
        cand_s.T[..., None],
        cand_d.T[..., None],
        cand_c.T[..., None],
        cand_sn.T[..., None],
        np.cos(cand_h).T[:, :, None, None],
        np.sin(cand_h).T[:, :, None, None],
        cand_v[:, :, 0].T[:, :, None, None],
        cand_v[:, :, 1].T[:, :, None, None],
        np.ones((1, 1, 1, 1), dtype=bool),
    )
    steps.put(slice(None), slice(0, 1), av, bodies, params.moving_speed_mps)
    replaying = _Seen(
        log_s[:, 1:].transpose(2, 0, 1)[:, None],
        log_d[:, 1:].transpose(2, 0, 1)[:, None],
        log_c[:, 1:].transpose(2, 0, 1)[:, None],
        log_sn[:, 1:].transpose(2, 0, 1)[:, None],
        np.cos(log_h[1:]).T[:, None, None],
        np.sin(log_h[1:]).T[:, None, None],
        log_v[1:, :, 0].T[:, None, None],
        log_v[1:, :, 1].T[:, None, None],
        log_valid[1:].T[:, None, None],
    )
    steps.put(slice(None), slice(1, 1 + n_replay), replaying, bodies, params.moving_speed_mps)
    start = _first_step_off_log(steps, closer, unseen, s_log, bodies, params.lookahead_m)

    lag = np.zeros((n_cand, n_react, n_time))
    s = np.broadcast_to(s_log, (n_cand, n_react, n_time)).copy()
    log_step = np.diff(s_log, axis=1)  # (R, 60)
    start_speed = np.linalg.norm(scenario.history_velocity_mps[follower_agents, CURRENT_STEP], axis=-1)
    speed = np.broadcast_to(log_step[:, start - 1] / STEP_S if start else start_speed, (n_cand, n_react))
    rows, cols = np.arange(n_cand)[:, None], np.arange(n_react)[None, :]
    # Reactive vehicles that can never be on another follower's path need not be placed on them.
    bound = float((half_length_j + half_width_j).max() + bodies.reach_i.max()) + 1.0
    alongside = not _never_alongside(knot_projected[1], bound)
    for m in range(start, N_FUTURE_STEPS):
        if alongside:
            r_s, r_d, r_c, r_sn, r_h = knots.at(s[:, :, m])
            cos_h, sin_h = np.cos(r_h)[:, None], np.sin(r_h)[:, None]
            vel_x, vel_y = speed[:, None] * cos_h, speed[:, None] * sin_h
            react = _Seen(r_s, r_d, r_c, r_sn, cos_h, sin_h, vel_x, vel_y, react_seen[m])
            steps.put(m, slice(1 + n_replay, None), react, bodies, params.moving_speed_mps)
        gap, ahead = _gap_ahead(steps.s_m[m], steps.along_m[m], steps.fits[m], s[:, :, m, None], bodies)
        ahead &= gap <= params.lookahead_m
        deviates = ahead & (unseen[m] | (gap < closer[m]))
        counts = deviates | ((lag[:, :, m, None] > params.deviation_tol_m) & steps.moving[m])
        # The leader is the nearest agent ahead; it shields those beyond it, and binds only if it counts.
        masked = np.where(ahead, gap, np.inf)
        nearest = np.argmin(masked, axis=2)
        lead_gap = np.where(counts[rows, cols, nearest], masked[rows, cols, nearest], np.inf)
        lead_speed = np.maximum(0.0, steps.speed_along_mps[m][rows, cols, nearest])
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
        step = np.where(np.isfinite(lead_gap), np.minimum(log_step[:, m], idm_step), log_step[:, m])
        lag[:, :, m + 1] = lag[:, :, m] + (log_step[:, m] - step)
        s[:, :, m + 1] = s_log[:, m + 1] - lag[:, :, m + 1]
        speed = step / STEP_S
    return lag, s


def _never_alongside(knot_d_m: NDArrayFloat, bound_m: float) -> bool:
    """Whether no reactive vehicle j can be on another follower i's path, by its knots' offsets (R_i, R_j, K).

    A vehicle's offset from a path is interpolated between those of the knots around it, so it stays
    beyond `bound_m` (the largest across extent plus reach, plus 1 m for rounding) when every knot
    of j lies beyond it on the same side of i's path. With one reactive vehicle this always holds.
    """
    d = knot_d_m[~np.eye(knot_d_m.shape[0], dtype=bool)]  # (pairs, K)
    return bool(np.all(np.abs(d) > bound_m) and np.all(np.sign(d[:, 1:]) == np.sign(d[:, :-1])))


def _first_step_off_log(
    steps: _Steps,
    closer: NDArrayFloat,
    unseen: NDArrayBool,
    s_log: NDArrayFloat,
    bodies: _Bodies,
    lookahead_m: float,
) -> int:
    """The first step at which the AV deviates as a leader of some follower still on its log.

    Before it nobody lags and no reactive vehicle deviates (each is where its log is), so every
    vehicle follows its log exactly and the rollout may start there (60: never).
    """
    s_i = s_log.T[:, None, :, None]
    gap, ahead = _gap_ahead(steps.s_m[..., :1], steps.along_m[..., :1], steps.fits[..., :1], s_i, bodies)
    deviates = ahead & (gap <= lookahead_m) & (unseen[..., :1] | (gap < closer[..., :1]))
    hits = np.flatnonzero(deviates.any(axis=(1, 2, 3)))
    return int(hits[0]) if hits.size else N_FUTURE_STEPS
