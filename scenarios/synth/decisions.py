"""Who gives way at each conflict: drawn from arrival times, once for the history, again at t = 49.

A pair's choice is drawn from the parties' arrival times at the conflict point (from their current
arc length and speed) plus Gaussian noise (`ARRIVAL_NOISE_S` each): the later arrival gives way.
Pedestrians have priority on crosswalks and never give way; nobody gives way to a held agent.

For the AV's conflicts the other party n is *responsive* with probability `coupling`: it then has no
fixed choice and answers the AV's observed motion by gap acceptance (`dynamics`). Otherwise it
decides on its own by the mirror image of the AV's rule (its own noise, the same arrival times), so
P(n gives way) is the same with and without coupling and `coupling` changes only how the two
futures depend on each other. Every draw (arrival noise, own noise, responsive flag) is made for
every AV partner whatever `coupling` is, so worlds at different couplings share them.

A choice is *committed* once its conflict gate has opened for either party (the other party came
within its approach window, see `dynamics.gates`): before that the choice has moved nobody. The
history (t = 0..49) runs on choices drawn at t = 0; at t = 49 every uncommitted pair is drawn again
from the state at t = 49 with the future's own random stream, so the history does not give it away.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from records.arrays import NDArrayBool, NDArrayFloat
from scenarios.synth.traffic import ARRIVAL_NOISE_S, Tables


@dataclass(frozen=True)
class Decisions:
    """Choices per continuation b and directed conflict pair p.

    `yields[b, p]`: ci gives way to cj (for a responsive pair, the party's own choice, unused while
    it is responsive); `responsive[b, p]`: the pair is decided by gap acceptance on the AV's motion.
    """

    yields: NDArrayBool  # (B, P)
    responsive: NDArrayBool  # (B, P)

    @property
    def batch(self) -> int:
        """B, the number of continuations."""
        return int(self.yields.shape[0])

    def repeat(self, b: int) -> Decisions:
        """The same (single) draw for `b` continuations."""
        if self.batch != 1:
            raise ValueError(f"only a single draw can be repeated, this holds {self.batch}")
        return Decisions(np.repeat(self.yields, b, axis=0), np.repeat(self.responsive, b, axis=0))


def draw(
    tables: Tables,
    s_m: NDArrayFloat,
    v_mps: NDArrayFloat,
    coupling: float,
    rng: np.random.Generator,
) -> Decisions:
    """Fresh choices for every pair from states (B, N); draws (B, N, N) + (B, N) + (B, N) numbers."""
    if not 0.0 <= coupling <= 1.0:
        raise ValueError(f"coupling must lie in [0, 1], got {coupling}")
    b, n = s_m.shape
    has = tables.has_conflict
    v1 = np.maximum(v_mps, 1.0)
    conflict = np.nan_to_num(tables.conflict_s_m)
    arrival_s = np.where(has, (conflict[None] - s_m[:, :, None]) / v1[:, :, None], 0.0)  # (B, N, N)
    noise_s = rng.normal(0.0, ARRIVAL_NOISE_S, (b, n, n))
    score = arrival_s - arrival_s.transpose(0, 2, 1) + noise_s - noise_s.transpose(0, 2, 1)
    is_ped, held = tables.is_ped, tables.held
    mat = has & (score > 0)  # antisymmetric score: > 0 means i arrives later
    mat |= has & ~is_ped[:, None] & is_ped[None, :]
    mat &= ~is_ped[:, None]
    mat &= ~held[None, :]
    own_score = (
        arrival_s[:, :, 0] - arrival_s[:, 0, :] + rng.normal(0.0, ARRIVAL_NOISE_S * np.sqrt(2.0), (b, n))
    )
    responsive = rng.random((b, n)) < coupling
    av = tables.av_conflict
    mat[:, 1:, 0] = np.where(av[None, 1:], own_score[:, 1:] > 0, mat[:, 1:, 0])
    yields = mat[:, tables.ci, tables.cj]
    return Decisions(yields, responsive[:, tables.ci] & tables.c_av[None, :])


def merge(committed: NDArrayBool, kept: Decisions, fresh: Decisions) -> Decisions:
    """`kept` where a pair is committed (B, P) (or (1, P)), `fresh` elsewhere."""
    return Decisions(
        np.where(committed, kept.yields, fresh.yields),
        np.where(committed, kept.responsive, fresh.responsive),
    )


@dataclass(frozen=True)
class AVChoices:
    """The AV's conflicts as per-agent arrays (B, N), for reports and tests."""

    av_conflict: NDArrayBool  # (N,)
    av_goes: NDArrayBool
    responsive: NDArrayBool
    yields_to_av: NDArrayBool  # intended answer: av_goes when responsive, else the own choice


def av_choices(tables: Tables, decisions: Decisions) -> AVChoices:
    """Per-agent view of the AV's conflicts."""
    b, n = decisions.batch, tables.n
    goes = np.zeros((b, n), dtype=bool)
    responsive = np.zeros((b, n), dtype=bool)
    own = np.zeros((b, n), dtype=bool)
    p_av_first = np.flatnonzero(tables.ci == 0)  # the AV gives way to cj?
    goes[:, tables.cj[p_av_first]] = ~decisions.yields[:, p_av_first]
    p_to_av = np.flatnonzero(tables.cj == 0)
    responsive[:, tables.ci[p_to_av]] = decisions.responsive[:, p_to_av]
    own[:, tables.ci[p_to_av]] = decisions.yields[:, p_to_av]
    av = tables.av_conflict[None, :]
    goes &= av
    return AVChoices(tables.av_conflict, goes, responsive & av, av & np.where(responsive, goes, own))
