"""One 0.1 s step of the synthetic traffic, vectorized over B continuations of one scene ((B, N) states).

Every agent accelerates by IDM towards its desired speed, the most constraining leader binding:
real leaders on shared lanes and, at conflicts, a virtual stopped obstacle at the stop point.

Conflict gate. For a directed pair (i gives way to j) the gate is open while j is within its
approach window of the conflict (distance < v_j * lookahead_j + 8 m, the agent's `AgentPlan.lookahead_s`,
`traffic.LOOKAHEAD_S` by default) and has not cleared it.
While the gate is open, i can still stop comfortably (`COMFORT_BRAKE_MPS2`) and has not given up
(stuck for more than `MAX_WAIT_S`), i waits before the conflict.

Responsive gap acceptance. An AV-conflict partner n drawn responsive (`decisions`) has no fixed
choice: at every step it gives way to the AV unless it observes the AV stopping short, i.e. the AV
is (nearly) stopped (< `OBSERVED_STOP_MPS`) or decelerating (> `OBSERVED_BRAKE_MPS2`, from its last
two speeds) hard enough to stop before the conflict point. Together with the gate, n accepts the
gap when the AV is outside its approach window, has cleared the conflict, or is seen stopping short.
The rule reads only the AV's state (arc length along its path, speed, last speed), so it answers
whatever the AV actually does: its own choice in the world, a candidate's motion in a held rollout.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from records.arrays import NDArrayBool, NDArrayFloat
from scenarios.synth.decisions import Decisions
from scenarios.synth.traffic import COMFORT_BRAKE_MPS2, MAX_WAIT_S, STEP_S, Tables

OBSERVED_STOP_MPS = 0.5
OBSERVED_BRAKE_MPS2 = 0.3


@dataclass(frozen=True)
class State:
    """The simulator's state at one step for B continuations: everything the next step needs."""

    s_m: NDArrayFloat  # (B, N) arc length along each path
    v_mps: NDArrayFloat  # (B, N)
    av_v_prev_mps: NDArrayFloat  # (B,) the AV's speed one step earlier (its observed deceleration)
    waited_s: NDArrayFloat  # (B, N) time stuck at a conflict
    gave_up: NDArrayBool  # (B, N) stopped waiting at conflicts

    @property
    def batch(self) -> int:
        """B, the number of continuations."""
        return int(self.s_m.shape[0])

    def repeat(self, b: int) -> State:
        """A single state copied for `b` continuations."""
        if self.batch != 1:
            raise ValueError(f"only a single state can be repeated, this holds {self.batch}")
        return State(
            np.repeat(self.s_m, b, axis=0),
            np.repeat(self.v_mps, b, axis=0),
            np.repeat(self.av_v_prev_mps, b, axis=0),
            np.repeat(self.waited_s, b, axis=0),
            np.repeat(self.gave_up, b, axis=0),
        )


def initial_state(tables: Tables) -> State:
    """The scene's state at t = 0 (one continuation)."""
    n = tables.n
    v0 = tables.v0_mps[None, :].copy()
    return State(tables.s0_m[None, :].copy(), v0, v0[:, 0].copy(), np.zeros((1, n)), np.zeros((1, n), bool))


def gates(tables: Tables, s_m: NDArrayFloat, v_mps: NDArrayFloat) -> NDArrayBool:
    """(B, P) whether each directed pair's conflict gate is open (cj near the conflict, not cleared)."""
    cj = tables.cj
    return ((tables.c_conflict_j_m - s_m[:, cj]) < v_mps[:, cj] * tables.lookahead_s[cj] + 8.0) & (
        s_m[:, cj] < tables.c_clear_m
    )


def av_stopping_short(tables: Tables, state: State) -> NDArrayBool:
    """(B, P) for each pair, whether the AV is seen stopping before cj's conflict point (cj = AV)."""
    v = state.v_mps[:, :1]
    decel = (state.av_v_prev_mps[:, None] - v) / STEP_S
    stop_m = v**2 / (2.0 * np.maximum(decel, 1e-6))
    room_m = tables.c_conflict_j_m[None, :] - state.s_m[:, :1] - tables.half_len_m[0]
    return (v < OBSERVED_STOP_MPS) | ((decel > OBSERVED_BRAKE_MPS2) & (stop_m < room_m))


def _max_by_agent(
    term: NDArrayFloat, order: np.ndarray, starts: np.ndarray, agents: np.ndarray, b: int, n: int
) -> NDArrayFloat:
    out = np.zeros((b, n))
    if len(order):
        out[:, agents] = np.maximum.reduceat(term[:, order], starts, axis=1)
    return out


@dataclass(frozen=True)
class _Reduce:
    order: np.ndarray
    starts: np.ndarray
    agents: np.ndarray


def reduction(tables: Tables) -> _Reduce:
    """How to take the per-agent maximum over the concatenated (following, conflict) pairs."""
    pair_i = np.concatenate([tables.fi, tables.ci])
    order = np.argsort(pair_i, kind="stable")
    sorted_i = pair_i[order]
    starts = np.flatnonzero(np.r_[True, sorted_i[1:] != sorted_i[:-1]]) if len(order) else order
    return _Reduce(order, starts, sorted_i[starts] if len(order) else order)


def step(
    tables: Tables,
    state: State,
    decisions: Decisions,
    red: _Reduce,
    av_next_s_m: NDArrayFloat | None = None,
) -> tuple[State, NDArrayBool]:
    """Advance one step; `av_next_s_m` (B,) holds the AV to that arc length instead of its rules.

    Returns the next state and the (B, P) gates of the current one.
    """
    tb = tables
    s, v = state.s_m, state.v_mps
    b, n = s.shape
    s_lead = s[:, tb.fj]
    pos_in_i = s_lead + tb.f_offset_m
    ahead = (s_lead >= tb.f_from_m) & (s_lead <= tb.f_to_m) & (pos_in_i > s[:, tb.fi])
    follow_gap = np.where(ahead, pos_in_i - s[:, tb.fi] - tb.f_len_m, np.inf)
    gate = gates(tb, s, v)
    yields = decisions.yields
    if tb.c_av.any():
        yields = np.where(decisions.responsive, ~av_stopping_short(tb, state), yields)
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
    interaction = _max_by_agent(term, red.order, red.starts, red.agents, b, n)
    free = 1.0 - (v / np.maximum(tb.desired_mps, 0.1)) ** 4
    accel = np.clip(tb.accel_max_mps2 * (free - interaction), -8.0, tb.accel_max_mps2)
    v_new = np.where(tb.held, 0.0, np.maximum(v + accel * STEP_S, 0.0))
    s_new = np.minimum(s + v_new * STEP_S, tb.path_end_m)
    v_new = np.where(s_new >= tb.path_end_m, 0.0, v_new)
    if av_next_s_m is not None:
        s_new[:, 0] = av_next_s_m
        v_new[:, 0] = (av_next_s_m - s[:, 0]) / STEP_S
    stuck = np.zeros((b, n), dtype=bool)
    rows, cols = np.nonzero(waiting)
    stuck[rows, tb.ci[cols]] = True
    stuck &= v_new < 0.3
    waited_s = np.where(stuck, state.waited_s + STEP_S, 0.0)
    gave_up = state.gave_up | (waited_s > MAX_WAIT_S)
    return State(s_new, v_new, v[:, 0].copy(), waited_s, gave_up), gate
