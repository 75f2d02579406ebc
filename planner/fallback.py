"""The marginal fallback: exact expectations of the cost under independent, persistent actor modes.

Each traffic actor a draws one mode m with probability p_am, independently of the others, and keeps
it for the whole horizon. Both expectations below are exact under that model (neither is a product
of per-actor expected costs):

- any collision: P(any overlap) = 1 - prod_a (1 - sum_m p_am o_am), o_am = actor a in mode m ever
  overlaps the candidate;
- closest clearance: E[mean_t f(min_a r_{a, m_a, t})] = mean_t E[f(R_t)], R_t = min_a r_{a, m_a, t},
  with the distribution of the minimum of independent actors from survival functions,
  P(R_t > x) = prod_a P(r_{a, t} > x), evaluated over the sorted support of values. Only values
  inside the clearance margin matter (f = 0 beyond it), so the sweep runs over those alone.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ingest.typing import NDArrayFloat
from planner.costs import clearance_penalty


def _check_probs(probs: NDArrayFloat, n_actors: int, n_modes: int) -> None:
    if probs.shape != (n_actors, n_modes):
        raise ValueError(
            f"marginal probabilities must be (A, M) = ({n_actors}, {n_modes}), got {probs.shape}"
        )
    if np.any(probs < 0):
        raise ValueError("marginal probabilities must be non-negative")


def expected_collision(overlap_ever: npt.ArrayLike, traffic_probs: npt.ArrayLike) -> NDArrayFloat:
    """P(any overlap) (...) from o_am (..., A, M) booleans and p_am (A, M)."""
    o = np.asarray(overlap_ever, dtype=np.float64)
    probs = np.asarray(traffic_probs, dtype=np.float64)
    _check_probs(probs, o.shape[-2], o.shape[-1])
    # Probabilities summing to 1 within rounding can give 1 + 1e-16; a probability stays in [0, 1].
    hit = np.clip((o * probs).sum(axis=-1), 0.0, 1.0)  # (..., A) probability actor a overlaps
    return np.clip(1.0 - np.prod(1.0 - hit, axis=-1), 0.0, 1.0)


def expected_clearance_term(
    clearance_m: npt.ArrayLike, traffic_probs: npt.ArrayLike, margin_m: float
) -> NDArrayFloat:
    """E over joint actor modes of the time-mean clearance penalty of the closest actor -> (...).

    clearance_m (..., A, M, T): r_{a, m, t} >= 0 (+inf for no state); traffic_probs (A, M).
    """
    r = np.asarray(clearance_m, dtype=np.float64)
    probs = np.asarray(traffic_probs, dtype=np.float64)
    *lead, n_actors, n_modes, n_steps = r.shape
    _check_probs(probs, n_actors, n_modes)
    rows = np.moveaxis(r, -1, -3).reshape(-1, n_actors, n_modes)  # (R, A, M), R = prod(lead) * T
    expected = _expected_min_penalty(rows, probs, margin_m)
    return expected.reshape(*lead, n_steps).mean(axis=-1)


def _expected_min_penalty(values: NDArrayFloat, probs: NDArrayFloat, margin_m: float) -> NDArrayFloat:
    """E[f(min_a r_{a, m_a})] per row: values (R, A, M), probs (A, M), f the clearance penalty."""
    n_rows, _, n_modes = values.shape
    out = np.zeros(n_rows)
    row, actor, mode = np.nonzero((values < margin_m) & (probs[None] > 0))  # row-major: grouped by row
    if row.size == 0:
        return out
    val = values[row, actor, mode]
    prob = probs[actor, mode]
    # P(r_a <= v) counted up to and including this entry (ties broken by mode index), from the
    # actor's own six values: survival of actor a drops from 1 - before to 1 - incl at v.
    own = values[row, actor]  # (n, M)
    v = val[:, None]
    up_to = (own < v) | ((own == v) & (np.arange(n_modes)[None, :] <= mode[:, None]))
    incl = (probs[actor] * up_to).sum(axis=1)
    before = incl - prob
    with np.errstate(divide="ignore"):
        step_log = np.log(np.maximum(1.0 - incl, 0.0)) - np.log(np.maximum(1.0 - before, 1e-300))
    # Sweep each row's values in increasing order: log P(min > v_k) is a running sum of step_log.
    starts = np.flatnonzero(np.concatenate([[True], row[1:] != row[:-1]]))
    counts = np.diff(np.append(starts, len(row)))
    slot = np.repeat(np.arange(len(starts)), counts)
    pos = np.arange(len(row)) - np.repeat(starts, counts)
    width = int(counts.max())
    dense_val = np.full((len(starts), width), np.inf)
    dense_step = np.zeros((len(starts), width))
    dense_val[slot, pos] = val
    dense_step[slot, pos] = step_log
    order = np.argsort(dense_val, axis=1)
    dense_val = np.take_along_axis(dense_val, order, axis=1)
    survival = np.exp(np.cumsum(np.take_along_axis(dense_step, order, axis=1), axis=1))  # P(min > v_k)
    previous = np.concatenate([np.ones((len(starts), 1)), survival[:, :-1]], axis=1)
    out[row[starts]] = (clearance_penalty(dense_val, margin_m) * (previous - survival)).sum(axis=1)
    return out
