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

from records.arrays import NDArrayBool, NDArrayFloat, NDArrayInt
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
    return _gates(tables, s_m[:, tables.cj], v_mps[:, tables.cj], tables.lookahead_s[tables.cj])


def _gates(tables: Tables, s_j: NDArrayFloat, v_j: NDArrayFloat, lookahead_j: NDArrayFloat) -> NDArrayBool:
    return ((tables.c_conflict_j_m - s_j) < v_j * lookahead_j + 8.0) & (s_j < tables.c_clear_m)


def av_stopping_short(tables: Tables, state: State) -> NDArrayBool:
    """(B, P) for each pair, whether the AV is seen stopping before cj's conflict point (cj = AV)."""
    return stopping_short(tables, state.s_m[:, :1], state.v_mps[:, :1], state.av_v_prev_mps[:, None])


def stopping_short(
    tables: Tables, av_s_m: NDArrayFloat, av_v_mps: NDArrayFloat, av_v_prev_mps: NDArrayFloat
) -> NDArrayBool:
    """`av_stopping_short` from the AV's arc length, speed and last speed (..., 1): (..., P).

    A held AV's states are known before the rollout, so `continuation.run_future` evaluates this
    for every step at once.
    """
    decel = (av_v_prev_mps - av_v_mps) / STEP_S
    stop_m = av_v_mps**2 / (2.0 * np.maximum(decel, 1e-6))
    room_m = tables.c_conflict_j_m - av_s_m - tables.half_len_m[0]
    return (av_v_mps < OBSERVED_STOP_MPS) | ((decel > OBSERVED_BRAKE_MPS2) & (stop_m < room_m))


@dataclass(frozen=True)
class StepConstants:
    """What `step` reads from the tables, gathered once per scene instead of at every step.

    Following pairs are sorted by follower `fi` and conflict pairs by the party that gives way `ci`
    (`traffic.build_tables` lists both row-major); per-agent reductions over them are `reduceat`s
    starting at `follow_starts` / `conflict_starts`, for the agents `followers` / `yielders`.
    """

    jam_gap_m: NDArrayFloat  # per following pair, of its follower fi
    headway_s: NDArrayFloat
    dyn_scale: NDArrayFloat
    lookahead_j_s: NDArrayFloat  # per conflict pair, of agent cj
    desired_mps: NDArrayFloat  # per agent, floored at 0.1 m/s
    any_av_conflict: bool
    follow_starts: NDArrayInt
    followers: NDArrayInt
    conflict_starts: NDArrayInt
    yielders: NDArrayInt
    yielder_jam_gap_m: NDArrayFloat  # per yielder
    yielder_headway_s: NDArrayFloat
    yielder_dyn_scale: NDArrayFloat


def _group_starts(sorted_agents: NDArrayInt, what: str) -> tuple[NDArrayInt, NDArrayInt]:
    """(where each agent's run of pairs starts, which agent) of pairs sorted by that agent."""
    if np.any(np.diff(sorted_agents) < 0):
        raise ValueError(f"{what} pairs must be sorted by their reacting agent (traffic.build_tables)")
    if not len(sorted_agents):
        return sorted_agents, sorted_agents
    starts = np.flatnonzero(np.r_[True, sorted_agents[1:] != sorted_agents[:-1]])
    return starts, sorted_agents[starts]


def step_constants(tables: Tables) -> StepConstants:
    """The per-scene constants of `step`."""
    follow_starts, followers = _group_starts(tables.fi, "following")
    conflict_starts, yielders = _group_starts(tables.ci, "conflict")
    return StepConstants(
        jam_gap_m=tables.jam_gap_m[tables.fi],
        headway_s=tables.headway_s[tables.fi],
        dyn_scale=tables.dyn_scale[tables.fi],
        lookahead_j_s=tables.lookahead_s[tables.cj],
        desired_mps=np.maximum(tables.desired_mps, 0.1),
        any_av_conflict=bool(tables.c_av.any()),
        follow_starts=follow_starts,
        followers=followers,
        conflict_starts=conflict_starts,
        yielders=yielders,
        yielder_jam_gap_m=tables.jam_gap_m[yielders],
        yielder_headway_s=tables.headway_s[yielders],
        yielder_dyn_scale=tables.dyn_scale[yielders],
    )


def _interaction(wanted_m: NDArrayFloat, gap_m: NDArrayFloat) -> NDArrayFloat:
    """IDM's interaction term (s*/s)^2 (a gap of inf, no leader, gives 0)."""
    term: NDArrayFloat = (np.maximum(wanted_m, 0.0) / np.maximum(gap_m, 0.1)) ** 2
    return term


def step(
    tables: Tables,
    state: State,
    decisions: Decisions,
    const: StepConstants,
    av_next_s_m: NDArrayFloat | None = None,
    av_short: NDArrayBool | None = None,
) -> tuple[State, NDArrayBool]:
    """Advance one step; `av_next_s_m` (B,) holds the AV to that arc length instead of its rules.

    `av_short` (B, P) is `av_stopping_short` of this state when the caller has it already.
    Returns the next state and the (B, P) gates of the current one.

    Each agent brakes for its most constraining leader: the largest interaction term over its
    following pairs and its conflict pairs. A conflict's virtual leader stands still, so its term
    depends on the pair only through the gap, and decreases with it: the largest over an agent's
    conflicts is the term at its smallest virtual gap (exactly, as floating-point division and
    squaring are monotone), which saves evaluating the term per conflict pair.
    """
    tb = tables
    s, v = state.s_m, state.v_mps
    b, n = s.shape
    interaction = np.zeros((b, n))
    if len(tb.fi):
        s_lead = s[:, tb.fj]
        s_follow = s[:, tb.fi]
        pos_in_i = s_lead + tb.f_offset_m
        ahead = (s_lead >= tb.f_from_m) & (s_lead <= tb.f_to_m) & (pos_in_i > s_follow)
        follow_gap = np.where(ahead, pos_in_i - s_follow - tb.f_len_m, np.inf)
        v_f = v[:, tb.fi]
        wanted = const.jam_gap_m + v_f * const.headway_s + v_f * (v_f - v[:, tb.fj]) * const.dyn_scale
        term = _interaction(wanted, follow_gap)
        interaction[:, const.followers] = np.maximum.reduceat(term, const.follow_starts, axis=1)
    gate = _gates(tb, s[:, tb.cj], v[:, tb.cj], const.lookahead_j_s)
    waiting = np.zeros(gate.shape, dtype=bool)
    if len(tb.ci):
        yields = decisions.yields
        if const.any_av_conflict:
            short = av_stopping_short(tb, state) if av_short is None else av_short
            yields = np.where(decisions.responsive, ~short, yields)
        stop_gap = tb.c_stop_m - s[:, tb.ci]
        can_stop_m = v**2 / (2 * COMFORT_BRAKE_MPS2) - 1.0  # per agent, read per pair by its ci
        waiting = yields & gate & (stop_gap >= can_stop_m[:, tb.ci]) & ~state.gave_up[:, tb.ci]
        virtual_gap = np.where(waiting, np.maximum(stop_gap, 0.01), np.inf)
        nearest_gap = np.minimum.reduceat(virtual_gap, const.conflict_starts, axis=1)  # (B, yielders)
        v_y = v[:, const.yielders]
        wanted_y = (  # the virtual leader stands still
            const.yielder_jam_gap_m + v_y * const.yielder_headway_s + v_y * v_y * const.yielder_dyn_scale
        )
        interaction[:, const.yielders] = np.maximum(
            interaction[:, const.yielders], _interaction(wanted_y, nearest_gap)
        )
    free = 1.0 - (v / const.desired_mps) ** 4
    accel = np.minimum(np.maximum(tb.accel_max_mps2 * (free - interaction), -8.0), tb.accel_max_mps2)
    v_new = np.where(tb.held, 0.0, np.maximum(v + accel * STEP_S, 0.0))
    s_new = np.minimum(s + v_new * STEP_S, tb.path_end_m)
    v_new = np.where(s_new >= tb.path_end_m, 0.0, v_new)
    if av_next_s_m is not None:
        s_new[:, 0] = av_next_s_m
        v_new[:, 0] = (av_next_s_m - s[:, 0]) / STEP_S
    stuck = np.zeros((b, n), dtype=bool)  # waiting at any conflict, and (nearly) stopped
    if len(tb.ci):
        stuck[:, const.yielders] = np.logical_or.reduceat(waiting, const.conflict_starts, axis=1)
    stuck &= v_new < 0.3
    waited_s = np.where(stuck, state.waited_s + STEP_S, 0.0)
    gave_up = state.gave_up | (waited_s > MAX_WAIT_S)
    return State(s_new, v_new, v[:, 0].copy(), waited_s, gave_up), gate
