"""The synthetic world's simulation in two phases: the history (t = 0..49) and futures from t = 49.

`run_history` simulates t = 0..49 on choices drawn at t = 0 and returns the simulator's explicit
state at t = 49 (`Snapshot`): arc lengths, speeds, the AV's last speed, waiting clocks, and which
conflict choices are already committed (`decisions`). A future is then stepped t = 50..109 from the
snapshot, vectorized over B continuations:
- `world_future_decisions(snapshot, coupling, rng)` keeps the committed choices and draws the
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
    red = dynamics.reduction(tables)
    s_hist = np.empty((tables.n, CURRENT_STEP + 1))
    v_hist = np.empty((tables.n, CURRENT_STEP + 1))
    opened = np.zeros((1, len(tables.ci)), dtype=bool)
    for t in range(CURRENT_STEP):
        s_hist[:, t], v_hist[:, t] = state.s_m[0], state.v_mps[0]
        state, gate = dynamics.step(tables, state, choices, red)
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
    red = dynamics.reduction(tables)
    s_out = np.empty((b, tables.n, N_FUTURE_STEPS))
    v_out = np.empty((b, tables.n, N_FUTURE_STEPS))
    for k in range(N_FUTURE_STEPS):
        held = None if av_s_m is None else av_s_m[:, k]
        state, _ = dynamics.step(tables, state, decisions, red, held)
        s_out[:, :, k], v_out[:, :, k] = state.s_m, state.v_mps
    return s_out, v_out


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


def on_map(tables: Tables, s_m: NDArrayFloat) -> NDArrayBool:
    """(..., N, T) whether each agent is still on its path (has not run off the mapped area)."""
    return s_m < tables.path_end_m[:, None] - 0.01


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
    pair_p, pair_s = _near_segments(a, seg, pts)
    # The exact foot and squared distance of the kept (point, segment) pairs; the others read +inf
    # (they are certainly farther than the nearest segment), so argmin (first of ties) is unchanged.
    u = np.clip(np.sum((pts[pair_p] - a[pair_s]) * seg[pair_s], axis=1) / length2[pair_s], 0.0, 1.0)
    foot = a[pair_s] + u[:, None] * seg[pair_s]
    dist2 = np.full((len(pts), len(a)), np.inf)
    dist2[pair_p, pair_s] = np.sum((pts[pair_p] - foot) ** 2, axis=1)
    u_all = np.zeros((len(pts), len(a)))
    u_all[pair_p, pair_s] = u
    best = np.argmin(dist2, axis=1)
    # the simulator's arc length is the path index times PATH_SPACING_M (see traffic.positions)
    s = (lo + best + u_all[np.arange(len(best)), best]) * PATH_SPACING_M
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
    low = np.stack([ends[i:j].min(axis=0) for i, j in zip(start, stop, strict=True)])
    high = np.stack([ends[i:j].max(axis=0) for i, j in zip(start, stop, strict=True)])
    out = np.maximum(np.maximum(low[None] - pts[:, None], pts[:, None] - high[None]), 0.0)
    lower2 = np.sum(out**2, axis=2)  # (M, blocks) squared distance to each block's box
    first = np.argmin(lower2, axis=1)
    # the nearest vertex of the closest box's block bounds the distance to the nearest segment
    vertex = np.minimum(start[first][:, None] + np.arange(_BLOCK_SEGMENTS + 1), n_seg)
    upper2 = np.min(np.sum((ends[vertex] - pts[:, None]) ** 2, axis=2), axis=1)
    keep = lower2 <= upper2[:, None] * (1.0 + 1e-9) + 1e-9
    pair_p, pair_b = np.nonzero(keep)
    offsets = np.arange(_BLOCK_SEGMENTS)
    seg_idx = start[pair_b][:, None] + offsets[None]
    ok = seg_idx < n_seg
    return np.broadcast_to(pair_p[:, None], seg_idx.shape)[ok], seg_idx[ok]
