"""The oracle's reduction: D simulated continuations of one scenario -> six joint scene modes and marginals.

Pure numpy (no store, no simulator): the continuations come in as arrays, so the reduction can be
tested with draws built by hand and used with any simulator that can continue a scene from t = 49.

How modes are formed (docs/forecast_contract.md, "The oracle"):

- Invalid steps (an agent that ran off the end of its mapped path) hold the agent's last valid
  position, as the simulator itself does (it stops agents at the end of their path); before the
  first valid step the position at t = 49 is held.
- Joint distance between two continuations: the root of 1/2 the AV's mean squared displacement over
  the 60 steps plus 1/2 the traffic's mean squared displacement over every (actor, step); the AV and
  the traffic scene weigh the same, however many actors the scene has (AV only without traffic).
- k-medoids (k = 6) on that distance with a fixed initialisation: the first medoid is the most central
  continuation (least summed distance), each next one the continuation farthest from the medoids so
  far (farthest-point), ties to the lowest draw index; then alternate assignment (nearest medoid, ties
  to the lower mode) and medoid update (least summed distance within the cluster, ties to the lowest
  draw index) until nothing changes.
- A mode's trajectory is its medoid, a real continuation; its probability is its cluster's share of
  the D continuations, exactly. Modes are ordered by probability (ties by initialisation order), so
  mode 0 is the most probable, not constant velocity. A scene with fewer than six distinct futures
  leaves empty clusters: their modes repeat a medoid with probability 0.
- The marginal forecast (the fallback's) is the same k-medoids run on each agent's own
  continuations (its mean squared displacement over the 60 steps), six modes per agent.
- Support: a future (e.g. the recorded one) lies within the oracle's support when, for some mode with
  members, its distance to the mode's medoid is at most the farthest member's distance (the cluster
  radius) plus 1 cm (the precision recorded positions are stored at), both measured over the same
  (actor, step) pairs (those the future has).
- Dependence: the mutual information (bits) between each continuation's AV-only cluster (the AV
  marginal's label) and its traffic-only cluster (k-medoids on the traffic part of the joint
  distance), plug-in and Miller-Madow corrected.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from records.arrays import NDArrayBool, NDArrayFloat, NDArrayInt
from records.forecast import N_MODES, JointForecast, MarginalForecast

MAX_ITERATIONS = 100
# Squared distances below this (m^2) count as identical: the Gram-matrix distances carry rounding.
IDENTICAL_M2 = 1e-9
# Recorded futures are stored at float32-like precision (measured: 1e-4 m off the simulator's draw),
# so support allows this much beyond a cluster's radius.
SUPPORT_TOLERANCE_M = 0.01


def fill_invalid(xy_m: NDArrayFloat, valid: NDArrayBool, start_xy_m: NDArrayFloat) -> NDArrayFloat:
    """(D, N, F, 2) with each invalid step holding the last valid position (or `start_xy_m` (N, 2))."""
    xy = np.asarray(xy_m, dtype=np.float64)
    ok = np.asarray(valid, dtype=bool)
    steps = np.arange(ok.shape[-1])
    last = np.maximum.accumulate(np.where(ok, steps, -1), axis=-1)  # (D, N, F)
    held = np.take_along_axis(xy, np.maximum(last, 0)[..., None], axis=-2)
    start = np.broadcast_to(np.asarray(start_xy_m, dtype=np.float64)[None, :, None, :], xy.shape)
    return np.where((last >= 0)[..., None], held, start)


def squared_distances(features: NDArrayFloat) -> NDArrayFloat:
    """(..., D, D) squared Euclidean distances between the rows of (..., D, K), via a centred Gram matrix."""
    x = features - features.mean(axis=-2, keepdims=True)  # centring keeps the cancellation small
    norms = np.einsum("...dk,...dk->...d", x, x)
    gram = x @ np.swapaxes(x, -1, -2)
    d2 = norms[..., :, None] + norms[..., None, :] - 2.0 * gram
    d2 = np.maximum(d2, 0.0)
    d2[..., np.arange(d2.shape[-1]), np.arange(d2.shape[-1])] = 0.0
    return np.where(d2 < IDENTICAL_M2, 0.0, d2)


def joint_features(xy_m: NDArrayFloat) -> NDArrayFloat:
    """(D, K) rows whose squared distances are the joint distance's square (AV and traffic halves)."""
    d, n, f, _ = xy_m.shape
    av = xy_m[:, 0].reshape(d, -1) / np.sqrt(f)
    if n == 1:
        return av
    traffic = xy_m[:, 1:].reshape(d, -1) / np.sqrt((n - 1) * f)
    return np.concatenate([av, traffic], axis=1) * np.sqrt(0.5)


@dataclass(frozen=True)
class Clusters:
    """k-medoids of a batch of B distance matrices: medoid draw indices (B, k) and labels (B, D)."""

    medoids: NDArrayInt
    labels: NDArrayInt


def kmedoids(distance: NDArrayFloat, k: int = N_MODES) -> Clusters:
    """Deterministic k-medoids of each (D, D) matrix of `distance` (B, D, D); see the module docstring."""
    dist = np.asarray(distance, dtype=np.float64)
    b, d, _ = dist.shape
    rows = np.arange(b)
    medoids = np.empty((b, k), dtype=np.int64)
    medoids[:, 0] = np.argmin(dist.sum(axis=-1), axis=-1)
    nearest = dist[rows, medoids[:, 0]]  # (B, D) distance to the closest medoid so far
    for m in range(1, k):
        medoids[:, m] = np.argmax(nearest, axis=-1)
        nearest = np.minimum(nearest, dist[rows, medoids[:, m]])
    labels = np.full((b, d), -1, dtype=np.int64)
    for _ in range(MAX_ITERATIONS):
        to_medoids = np.take_along_axis(dist, medoids[:, :, None], axis=1)  # (B, k, D)
        new_labels = np.argmin(to_medoids, axis=1)  # ties -> lower mode
        if np.array_equal(new_labels, labels):
            break
        labels = new_labels
        member = labels[:, None, :] == np.arange(k)[None, :, None]  # (B, k, D)
        within = member.astype(np.float64) @ dist  # (B, k, D): summed distance of each draw to cluster k
        within = np.where(member, within, np.inf)
        best = np.argmin(within, axis=-1)  # ties -> lowest draw index
        medoids = np.where(member.any(axis=-1), best, medoids)
    return Clusters(medoids, labels)


def _mode_order(labels: NDArrayInt, k: int) -> tuple[NDArrayInt, NDArrayInt]:
    """(B, k) order of the clusters by descending size (ties by cluster index) and (B, k) sizes."""
    counts = (labels[:, None, :] == np.arange(k)[None, :, None]).sum(axis=-1)
    order = np.argsort(-counts, axis=-1, kind="stable")
    return order, np.take_along_axis(counts, order, axis=-1)


def entropy_bits(counts: NDArrayFloat) -> float:
    """Plug-in entropy (bits) of a histogram."""
    c = np.asarray(counts, dtype=np.float64).ravel()
    p = c[c > 0] / c.sum()
    return float(-(p * np.log2(p)).sum())


@dataclass(frozen=True)
class Dependence:
    """How much the AV's outcome tells about the traffic's over the D continuations (bits)."""

    n_draws: int
    n_av_outcomes: int  # non-empty AV-only clusters
    n_traffic_outcomes: int  # non-empty traffic-only clusters
    av_entropy_bits: float
    traffic_entropy_bits: float
    mutual_information_bits: float  # plug-in, >= 0
    mutual_information_mm_bits: float  # Miller-Madow bias-corrected (may be slightly negative)


def dependence(av_labels: NDArrayInt, traffic_labels: NDArrayInt) -> Dependence:
    """Mutual information of two labelings of the same draws, from their contingency table."""
    a = np.asarray(av_labels, dtype=np.int64)
    t = np.asarray(traffic_labels, dtype=np.int64)
    if a.shape != t.shape or a.ndim != 1 or a.size == 0:
        raise ValueError(f"labels must be two equal non-empty 1-d arrays, got {a.shape} and {t.shape}")
    table = np.zeros((a.max() + 1, t.max() + 1))
    np.add.at(table, (a, t), 1.0)
    h_a, h_t, h_at = entropy_bits(table.sum(axis=1)), entropy_bits(table.sum(axis=0)), entropy_bits(table)
    mi = max(h_a + h_t - h_at, 0.0)
    k_a, k_t, k_at = (int(np.count_nonzero(x)) for x in (table.sum(axis=1), table.sum(axis=0), table))
    correction = (k_at - k_a - k_t + 1) / (2.0 * a.size * np.log(2.0))
    return Dependence(a.size, k_a, k_t, h_a, h_t, mi, mi - correction)


@dataclass(frozen=True)
class OracleModes:
    """One scenario's reduction: the joint and marginal forecasts, and what the tests and tables need.

    `labels` (D,) is each continuation's joint mode (after ordering), `radius_m` (6,) each mode's
    cluster radius under the joint distance, `filled_xy_m` (D, N, F, 2) the continuations with invalid
    steps held (what every distance is measured on).
    """

    joint: JointForecast
    marginal: MarginalForecast
    labels: NDArrayInt
    medoids: NDArrayInt
    radius_m: NDArrayFloat
    dependence: Dependence
    filled_xy_m: NDArrayFloat


def reduce_continuations(
    xy_m: NDArrayFloat, valid: NDArrayBool, start_xy_m: NDArrayFloat, k: int = N_MODES
) -> OracleModes:
    """Six joint scene modes with their shares, six modes per agent, and the AV-traffic dependence.

    `xy_m` (D, N, F, 2) and `valid` (D, N, F): D continuations of the AV (index 0) and the scenario's
    traffic actors; `start_xy_m` (N, 2) their positions at t = 49 (held before a first valid step).
    """
    xy = np.asarray(xy_m, dtype=np.float64)
    if xy.ndim != 4 or xy.shape[-1] != 2 or np.shape(valid) != xy.shape[:3]:
        raise ValueError(f"continuations must be (D, N, F, 2) with valid (D, N, F); got {xy.shape}, "
                         f"{np.shape(valid)}")  # fmt: skip
    d, n, f, _ = xy.shape
    if d < 1 or not np.all(np.isfinite(xy[np.asarray(valid, dtype=bool)])):
        raise ValueError("continuations need at least one draw and finite valid positions")
    filled = fill_invalid(xy, valid, start_xy_m)
    batches = [joint_features(filled)]  # joint
    per_agent = filled.transpose(1, 0, 2, 3).reshape(n, d, f * 2) / np.sqrt(f)  # (N, D, 2F)
    if n > 1:
        batches.append(filled[:, 1:].reshape(d, -1) / np.sqrt((n - 1) * f))  # traffic only
    d2 = [squared_distances(x[None]) for x in batches] + [squared_distances(per_agent)]
    dist = np.sqrt(np.concatenate(d2, axis=0))  # (B, D, D): joint, [traffic], agents...
    clusters = kmedoids(dist, k)
    order, counts = _mode_order(clusters.labels, k)
    medoids = np.take_along_axis(clusters.medoids, order, axis=-1)  # (B, k), most probable first
    probs = counts / d
    rank = np.argsort(order, axis=-1)  # cluster index -> mode index
    labels = np.take_along_axis(rank, clusters.labels, axis=-1)  # (B, D) mode of every draw

    joint_xy = filled[medoids[0]]  # (k, N, F, 2)
    to_medoid = dist[0][medoids[0][labels[0]], np.arange(d)]  # (D,) each draw to its mode's medoid
    radius = np.zeros(k)
    np.maximum.at(radius, labels[0], to_medoid)
    agent_b = 2 if n > 1 else 1
    agent_medoids = medoids[agent_b:]  # (N, k)
    agent_xy = filled[agent_medoids, np.arange(n)[:, None]]  # (N, k, F, 2)
    joint = JointForecast(
        av_xy_m=np.ascontiguousarray(joint_xy[:, 0]),
        traffic_xy_m=np.ascontiguousarray(joint_xy[:, 1:]),
        probs=probs[0].astype(np.float64),
    )
    marginal = MarginalForecast(
        av_xy_m=np.ascontiguousarray(agent_xy[0]),
        av_probs=probs[agent_b].astype(np.float64),
        traffic_xy_m=np.ascontiguousarray(agent_xy[1:]),
        traffic_probs=probs[agent_b + 1 :].astype(np.float64).reshape(n - 1, k),
    )
    traffic_labels = labels[1] if n > 1 else np.zeros(d, dtype=np.int64)
    return OracleModes(
        joint=joint,
        marginal=marginal,
        labels=labels[0],
        medoids=medoids[0],
        radius_m=radius,
        dependence=dependence(labels[agent_b], traffic_labels),
        filled_xy_m=filled,
    )


def within_support(modes: OracleModes, future_xy_m: NDArrayFloat, future_valid: NDArrayBool) -> bool:
    """Whether a future (N, F, 2) with its valid steps (N, F) lies within the oracle's support.

    Distances are the joint distance restricted to the future's valid (agent, step) pairs, for the
    future and for every continuation to its mode's medoid alike (see the module docstring).
    """
    ok = np.asarray(future_valid, dtype=bool)
    if not ok.any():
        return True  # nothing recorded: no evidence against any mode
    draws = modes.filled_xy_m  # (D, N, F, 2)
    d, n, f, _ = draws.shape
    weight = np.zeros((n, f))
    if n == 1 or not ok[1:].any():
        weight[0] = ok[0] / max(ok[0].sum(), 1)
    elif not ok[0].any():
        weight[1:] = ok[1:] / ok[1:].sum()
    else:
        weight[0] = 0.5 * ok[0] / ok[0].sum()
        weight[1:] = 0.5 * ok[1:] / ok[1:].sum()

    def dist(a: NDArrayFloat, b: NDArrayFloat) -> NDArrayFloat:
        sq = ((a - b) ** 2).sum(axis=-1)  # (..., N, F)
        return np.sqrt((sq * weight).sum(axis=(-2, -1)))

    medoid_xy = draws[modes.medoids]  # (k, N, F, 2)
    member_dist = dist(draws, medoid_xy[modes.labels])  # (D,)
    radius = np.zeros(len(modes.medoids))
    np.maximum.at(radius, modes.labels, member_dist)
    future = np.where(ok[..., None], np.asarray(future_xy_m, dtype=np.float64), 0.0)
    to_modes = dist(np.where(ok[..., None], medoid_xy, 0.0), future[None])
    occupied = np.bincount(modes.labels, minlength=len(modes.medoids)) > 0
    return bool(np.any(occupied & (to_modes <= radius + SUPPORT_TOLERANCE_M)))
