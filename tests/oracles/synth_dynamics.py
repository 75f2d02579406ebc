"""Oracle of the synthetic world's step and path projection, written as the rules read.

`scenarios.synth.dynamics.step` takes shortcuts for speed (constants gathered once per scene, the
largest conflict term per agent taken at its smallest virtual gap, a held AV's observed stopping
evaluated for all steps at once) and `continuation.project_onto_path` prunes segments by block
bounds. Here every pair's IDM interaction term is evaluated and the maximum taken over all of an
agent's pairs, every state's stopping test is made from that state, and the projection compares
every segment of the stretch. The production code must give the same floats, bit for bit. Never
imported by production code.
"""

from __future__ import annotations

import numpy as np

from records.arrays import NDArrayFloat
from scenarios.synth.continuation import Snapshot
from scenarios.synth.decisions import Decisions
from scenarios.synth.dynamics import OBSERVED_BRAKE_MPS2, OBSERVED_STOP_MPS, State
from scenarios.synth.traffic import COMFORT_BRAKE_MPS2, MAX_WAIT_S, PATH_SPACING_M, STEP_S, Tables


def step(
    tables: Tables, state: State, decisions: Decisions, av_next_s_m: NDArrayFloat | None = None
) -> State:
    """One step of every agent: IDM towards its desired speed, braking for its most constraining leader."""
    tb = tables
    s, v = state.s_m, state.v_mps
    b, n = s.shape
    s_lead = s[:, tb.fj]
    pos_in_i = s_lead + tb.f_offset_m
    ahead = (s_lead >= tb.f_from_m) & (s_lead <= tb.f_to_m) & (pos_in_i > s[:, tb.fi])
    follow_gap = np.where(ahead, pos_in_i - s[:, tb.fi] - tb.f_len_m, np.inf)
    cj = tb.cj
    gate = ((tb.c_conflict_j_m - s[:, cj]) < v[:, cj] * tb.lookahead_s[cj] + 8.0) & (s[:, cj] < tb.c_clear_m)
    yields = decisions.yields
    if tb.c_av.any():
        v_av = v[:, :1]
        decel = (state.av_v_prev_mps[:, None] - v_av) / STEP_S
        stop_m = v_av**2 / (2.0 * np.maximum(decel, 1e-6))
        room_m = tb.c_conflict_j_m[None, :] - s[:, :1] - tb.half_len_m[0]
        short = (v_av < OBSERVED_STOP_MPS) | ((decel > OBSERVED_BRAKE_MPS2) & (stop_m < room_m))
        yields = np.where(decisions.responsive, ~short, yields)
    stop_gap = tb.c_stop_m - s[:, tb.ci]
    v_i = v[:, tb.ci]
    waiting = yields & gate & (stop_gap >= v_i**2 / (2 * COMFORT_BRAKE_MPS2) - 1.0) & ~state.gave_up[:, tb.ci]
    virtual_gap = np.where(waiting, np.maximum(stop_gap, 0.01), np.inf)
    gaps = np.concatenate([follow_gap, virtual_gap], axis=1)
    lead_v = np.concatenate([v[:, tb.fj], np.zeros((b, len(tb.ci)))], axis=1)
    pair_i = np.concatenate([tb.fi, tb.ci])
    v_pair = v[:, pair_i]
    wanted = (
        tb.jam_gap_m[pair_i]
        + v_pair * tb.headway_s[pair_i]
        + v_pair * (v_pair - lead_v) * tb.dyn_scale[pair_i]
    )
    with np.errstate(invalid="ignore"):
        term = np.where(np.isfinite(gaps), (np.maximum(wanted, 0.0) / np.maximum(gaps, 0.1)) ** 2, 0.0)
    interaction = np.zeros((b, n))
    for p, agent in enumerate(pair_i):  # the most constraining leader of each agent
        interaction[:, agent] = np.maximum(interaction[:, agent], term[:, p])
    free = 1.0 - (v / np.maximum(tb.desired_mps, 0.1)) ** 4
    accel = np.clip(tb.accel_max_mps2 * (free - interaction), -8.0, tb.accel_max_mps2)
    v_new = np.where(tb.held, 0.0, np.maximum(v + accel * STEP_S, 0.0))
    s_new = np.minimum(s + v_new * STEP_S, tb.path_end_m)
    v_new = np.where(s_new >= tb.path_end_m, 0.0, v_new)
    if av_next_s_m is not None:
        s_new[:, 0] = av_next_s_m
        v_new[:, 0] = (av_next_s_m - s[:, 0]) / STEP_S
    stuck = np.zeros((b, n), dtype=bool)
    for p, agent in enumerate(tb.ci):
        stuck[:, agent] |= waiting[:, p]
    stuck &= v_new < 0.3
    waited_s = np.where(stuck, state.waited_s + STEP_S, 0.0)
    return State(s_new, v_new, v[:, 0].copy(), waited_s, state.gave_up | (waited_s > MAX_WAIT_S))


def run_future(
    snapshot: Snapshot, decisions: Decisions, av_s_m: NDArrayFloat | None = None
) -> tuple[NDArrayFloat, NDArrayFloat]:
    """60 steps from the snapshot for B = decisions.batch continuations: s, v (B, N, 60)."""
    b = decisions.batch
    state = snapshot.state.repeat(b)
    s_out, v_out = [], []
    for k in range(av_s_m.shape[1] if av_s_m is not None else 60):
        state = step(snapshot.tables, state, decisions, None if av_s_m is None else av_s_m[:, k])
        s_out.append(state.s_m)
        v_out.append(state.v_mps)
    return np.stack(s_out, axis=-1), np.stack(v_out, axis=-1)


def project_onto_path(
    path_m: NDArrayFloat, xy_m: NDArrayFloat, s_from_m: float, ahead_m: float = 250.0
) -> NDArrayFloat:
    """Arc lengths of points (..., 2) on the nearest segment (first of ties) of the searched stretch."""
    lo = max(int((s_from_m - 10.0) / PATH_SPACING_M), 0)
    hi = min(int((s_from_m + ahead_m) / PATH_SPACING_M) + 1, len(path_m) - 1)
    a, seg = path_m[lo:hi], np.diff(path_m[lo : hi + 1], axis=0)
    pts = xy_m.reshape(-1, 2)
    length2 = np.maximum(np.sum(seg**2, axis=1), 1e-12)
    rel = pts[:, None, :] - a[None]
    u = np.clip(np.sum(rel * seg[None], axis=2) / length2, 0.0, 1.0)
    foot = a[None] + u[..., None] * seg[None]
    dist2 = np.sum((pts[:, None, :] - foot) ** 2, axis=2)
    best = np.argmin(dist2, axis=1)
    return ((lo + best + u[np.arange(len(pts)), best]) * PATH_SPACING_M).reshape(xy_m.shape[:-1])
