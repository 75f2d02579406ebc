"""The synthetic world's simulation in two phases: the history (t = 0..49) and futures from t = 49.

`run_history` simulates t = 0..49 on choices drawn at t = 0 and returns the simulator's explicit
state at t = 49 (`Snapshot`): arc lengths, speeds, the AV's last speed, waiting clocks, and which
conflict choices are already committed (`decisions`). A future is then stepped t = 50..109 from the
snapshot, vectorized over B continuations:
- `future_decisions(snapshot, coupling, rng)` keeps the committed choices and draws the
  others from the state at t = 49 with `rng` (the world's own future stream, or a fresh one);
- `run_future(snapshot, decisions, av_s_m=None)` steps the batch; with `av_s_m` (B, 60) the AV is
  held to those arc lengths along its path and everybody else follows the world's rules, answering
  the AV's actual motion (responsive gap acceptance in `dynamics`).
`simulate` is the world's own run (history + one future from the future stream); a held rollout
with the AV held to the world's own AV arc lengths and the same future draws reproduces it.
`project_onto_path` maps a trajectory (a planner's candidate) onto the AV's path as arc lengths;
lateral deviations from the path are not simulated (they move nobody in this world).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from records.arrays import NDArrayBool, NDArrayFloat, NDArrayInt
from scenarios.synth import decisions as dec
from scenarios.synth import dynamics
from scenarios.synth.roads import RoadNetwork
from scenarios.synth.traffic import (
    CURRENT_STEP,
    N_FUTURE_STEPS,
    PATH_SPACING_M,
    STEP_S,
    AgentPlan,
    SimResult,
    Tables,
    build_tables,
    positions,
)


@dataclass(frozen=True)
class Snapshot:
    """The simulator at t = 49 (one continuation) and its history t = 0..49."""

    tables: Tables
    state: dynamics.State  # batch 1
    history_s_m: NDArrayFloat  # (N, 50)
    history_v_mps: NDArrayFloat  # (N, 50)
    history_decisions: dec.Decisions  # batch 1
    committed: NDArrayBool  # (1, P) pairs whose gate opened for either party by t = 49


def run_history(
    plans: list[AgentPlan],
    network: RoadNetwork,
    coupling: float,
    rng: np.random.Generator,
    conflicts: dict | None = None,
) -> Snapshot:
    """Tabulate the scene, draw styles and t = 0 choices from `rng`, and simulate t = 0..49."""
    if not 0.0 <= coupling <= 1.0:
        raise ValueError(f"coupling must lie in [0, 1], got {coupling}")
    tables = build_tables(plans, network, rng, conflicts)
    state = dynamics.initial_state(tables)
    choices = dec.draw(tables, state.s_m, state.v_mps, coupling, rng)
    const = dynamics.step_constants(tables)
    s_hist = np.empty((tables.n, CURRENT_STEP + 1))
    v_hist = np.empty((tables.n, CURRENT_STEP + 1))
    opened = np.zeros((1, len(tables.ci)), dtype=bool)
    for t in range(CURRENT_STEP):
        s_hist[:, t], v_hist[:, t] = state.s_m[0], state.v_mps[0]
        state, gate = dynamics.step(tables, state, choices, const)
        opened |= gate
    s_hist[:, CURRENT_STEP], v_hist[:, CURRENT_STEP] = state.s_m[0], state.v_mps[0]
    opened |= dynamics.gates(tables, state.s_m, state.v_mps)
    committed = opened | opened[:, tables.rev]
    return Snapshot(tables, state, s_hist, v_hist, choices, committed)


def future_decisions(
    snapshot: Snapshot, coupling: float, rng: np.random.Generator, n_draws: int = 1
) -> dec.Decisions:
    """Committed choices kept, the others drawn afresh from the state at t = 49 (B = n_draws)."""
    state = snapshot.state.repeat(n_draws)
    fresh = dec.draw(snapshot.tables, state.s_m, state.v_mps, coupling, rng)
    return dec.merge(snapshot.committed, snapshot.history_decisions.repeat(n_draws), fresh)


def run_future(
    snapshot: Snapshot, decisions: dec.Decisions, av_s_m: NDArrayFloat | None = None
) -> tuple[NDArrayFloat, NDArrayFloat]:
    """Step t = 50..109 for B = decisions.batch continuations: (s (B, N, 60), v (B, N, 60)).

    `av_s_m` (B, 60) holds the AV to those arc lengths at t = 50..109.
    """
    tables, b = snapshot.tables, decisions.batch
    if av_s_m is not None and av_s_m.shape != (b, N_FUTURE_STEPS):
        raise ValueError(f"held AV arc lengths must be ({b}, {N_FUTURE_STEPS}), got {av_s_m.shape}")
    state = snapshot.state.repeat(b)
    const = dynamics.step_constants(tables)
    short = None if av_s_m is None or not const.any_av_conflict else _held_stopping_short(snapshot, av_s_m)
    s_out = np.empty((b, tables.n, N_FUTURE_STEPS))
    v_out = np.empty((b, tables.n, N_FUTURE_STEPS))
    for k in range(N_FUTURE_STEPS):
        held = None if av_s_m is None else av_s_m[:, k]
        state, _ = dynamics.step(tables, state, decisions, const, held, None if short is None else short[k])
        s_out[:, :, k], v_out[:, :, k] = state.s_m, state.v_mps
    return s_out, v_out


def _held_stopping_short(snapshot: Snapshot, av_s_m: NDArrayFloat) -> NDArrayBool:
    """(60, B, P) `dynamics.av_stopping_short` of the states at t = 49..108 of an AV held to `av_s_m` (B, 60).

    The held AV's arc length, speed and last speed at every step are known before the rollout (the
    speeds as `dynamics.step` sets them), so all steps are evaluated at once.
    """
    b = av_s_m.shape[0]
    s_av = np.concatenate(
        [np.repeat(snapshot.state.s_m[:, :1], b, axis=0), av_s_m[:, :-1]], axis=1
    )  # (B, 60)
    v_av = np.empty_like(s_av)
    v_av[:, 0] = snapshot.state.v_mps[0, 0]
    v_av[:, 1:] = (av_s_m[:, :-1] - s_av[:, :-1]) / STEP_S
    v_prev = np.empty_like(s_av)
    v_prev[:, 0] = snapshot.state.av_v_prev_mps[0]
    v_prev[:, 1:] = v_av[:, :-1]
    return dynamics.stopping_short(snapshot.tables, s_av.T[..., None], v_av.T[..., None], v_prev.T[..., None])


def av_component(tables: Tables) -> NDArrayBool:
    """(N,) agents linked to the AV through following or conflict pairs, transitively (AV included).

    Agents outside it move the same whatever the AV does: nothing they react to can depend on it.
    """
    linked = np.zeros(tables.n, dtype=bool)
    linked[0] = True
    src = np.concatenate([tables.fi, tables.ci])  # src reacts to dst
    dst = np.concatenate([tables.fj, tables.cj])
    while True:
        grown = linked.copy()
        grown[src[linked[dst]]] = True
        if np.array_equal(grown, linked):
            return linked
        linked = grown


def on_map(tables: Tables, s_m: NDArrayFloat, agents: NDArrayInt | None = None) -> NDArrayBool:
    """(..., N, T) whether each agent is still on its path (has not run off the mapped area).

    With `agents` (A,), `s_m` (..., A, T) holds those agents only.
    """
    end_m = tables.path_end_m if agents is None else tables.path_end_m[agents]
    return s_m < end_m[:, None] - 0.01


def world_run(
    plans: list[AgentPlan],
    network: RoadNetwork,
    coupling: float,
    rng: np.random.Generator,
    future_rng: np.random.Generator,
    conflicts: dict | None = None,
) -> tuple[Snapshot, dec.Decisions, SimResult]:
    """The world's own 110-step run: history from `rng`, the future's choices from `future_rng`."""
    snapshot = run_history(plans, network, coupling, rng, conflicts)
    choices = future_decisions(snapshot, coupling, future_rng)
    s_f, v_f = run_future(snapshot, choices)
    s_all = np.concatenate([snapshot.history_s_m, s_f[0]], axis=1)
    v_all = np.concatenate([snapshot.history_v_mps, v_f[0]], axis=1)
    xy, heading, velocity = positions(snapshot.tables, s_all, v_all)
    av = dec.av_choices(snapshot.tables, choices)
    sim = SimResult(
        xy,
        heading,
        velocity,
        on_map(snapshot.tables, s_all),
        av.av_conflict,
        av.av_goes[0],
        av.yields_to_av[0],
        av.responsive[0],
    )
    return snapshot, choices, sim


def simulate(
    plans: list[AgentPlan],
    network: RoadNetwork,
    coupling: float,
    rng: np.random.Generator,
    future_rng: np.random.Generator | None = None,
) -> SimResult:
    """`world_run`'s result only; without `future_rng` the future stream is seeded from `rng`."""
    if future_rng is None:
        future_rng = np.random.default_rng(int(rng.integers(2**63)))
    return world_run(plans, network, coupling, rng, future_rng)[2]


def project_onto_path(
    path_m: NDArrayFloat, xy_m: NDArrayFloat, s_from_m: float, ahead_m: float = 250.0
) -> NDArrayFloat:
    """The simulator's arc lengths (...,) of points (..., 2) projected onto an agent's (K, 2) path.

    Only the stretch [s_from_m - 10 m, s_from_m + ahead_m] is searched, so a path that passes near
    itself elsewhere cannot capture the points.
    """
    k = len(path_m)
    lo = max(int((s_from_m - 10.0) / PATH_SPACING_M), 0)
    hi = min(int((s_from_m + ahead_m) / PATH_SPACING_M) + 1, k - 1)
    a, seg = path_m[lo:hi], np.diff(path_m[lo : hi + 1], axis=0)  # segments a -> a + seg
    pts = xy_m.reshape(-1, 2)
    length2 = np.maximum(np.sum(seg**2, axis=1), 1e-12)
    pair_p, pair_s = _near_segments(a, seg, pts)  # sorted by point, then segment
    # The exact foot and squared distance of the kept (point, segment) pairs only: the others are
    # certainly farther than the nearest segment, so the first pair of least distance per point is
    # the first-of-ties nearest segment over the whole stretch.
    # (x and y apart: the same sums of two terms as over a last axis of 2, without its overhead)
    px, py, ax, ay = pts[pair_p, 0], pts[pair_p, 1], a[pair_s, 0], a[pair_s, 1]
    sx, sy = seg[pair_s, 0], seg[pair_s, 1]
    u = np.minimum(np.maximum(((px - ax) * sx + (py - ay) * sy) / length2[pair_s], 0.0), 1.0)
    dist2 = (px - (ax + u * sx)) ** 2 + (py - (ay + u * sy)) ** 2
    starts = np.flatnonzero(np.r_[True, pair_p[1:] != pair_p[:-1]])
    least = np.minimum.reduceat(dist2, starts)
    is_least = np.flatnonzero(dist2 == np.repeat(least, np.diff(np.r_[starts, len(dist2)])))
    first = is_least[np.r_[True, pair_p[is_least][1:] != pair_p[is_least][:-1]]]
    # the simulator's arc length is the path index times PATH_SPACING_M (see traffic.positions)
    s = (lo + pair_s[first] + u[first]) * PATH_SPACING_M
    return s.reshape(xy_m.shape[:-1])


_BLOCK_SEGMENTS = 16


def _near_segments(a: NDArrayFloat, seg: NDArrayFloat, pts: NDArrayFloat) -> tuple[NDArrayInt, NDArrayInt]:
    """(point, segment) index pairs that may hold each point's nearest segment (a superset of it).

    Segments are grouped in blocks of `_BLOCK_SEGMENTS` with their bounding boxes; a block is kept
    for a point when its box is within the point's distance to the nearest vertex of the closest
    block, padded for rounding (a segment lies in its block's box, so a dropped block is farther).
    """
    n_seg = len(a)
    n_block = -(-n_seg // _BLOCK_SEGMENTS)
    ends = np.concatenate([a, a[-1:] + seg[-1:]])  # the K vertices of the stretch
    start = np.arange(n_block) * _BLOCK_SEGMENTS
    stop = np.minimum(start + _BLOCK_SEGMENTS, n_seg) + 1  # vertex range of each block
    last = ends[stop - 1]  # each block's last vertex, which it shares with the next block
    low = np.minimum(np.minimum.reduceat(ends[:n_seg], start, axis=0), last)
    high = np.maximum(np.maximum.reduceat(ends[:n_seg], start, axis=0), last)
    px, py = pts[:, 0, None], pts[:, 1, None]
    out_x = np.maximum(np.maximum(low[:, 0] - px, px - high[:, 0]), 0.0)
    out_y = np.maximum(np.maximum(low[:, 1] - py, py - high[:, 1]), 0.0)
    lower2 = out_x**2 + out_y**2  # (M, blocks) squared distance to each block's box
    first = np.argmin(lower2, axis=1)
    # the nearest vertex of the closest box's block bounds the distance to the nearest segment
    vertex = np.minimum(start[first][:, None] + np.arange(_BLOCK_SEGMENTS + 1), n_seg)
    upper2 = np.min((ends[vertex, 0] - px) ** 2 + (ends[vertex, 1] - py) ** 2, axis=1)
    keep = lower2 <= upper2[:, None] * (1.0 + 1e-9) + 1e-9
    pair_p, pair_b = np.nonzero(keep)
    offsets = np.arange(_BLOCK_SEGMENTS)
    seg_idx = start[pair_b][:, None] + offsets[None]
    ok = seg_idx < n_seg
    return np.broadcast_to(pair_p[:, None], seg_idx.shape)[ok], seg_idx[ok]
