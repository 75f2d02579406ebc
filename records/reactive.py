"""Traffic that answers each candidate: the input of the reactive outcomes (issue 15).

Produced by a rollout rule (`records.choices.ReactiveRule`) for one scenario and its candidates,
consumed by the reactive outcome scoring exactly as the recorded futures are by the recorded one.
Shapes: C candidates (the `CandidateSet` order), A = `Scenario.n_traffic` traffic actors in
`Scenario.track_ids[1:]` order, F = 60 future steps; everything in the scenario's AV frame.
"""

from __future__ import annotations

from dataclasses import dataclass

from records.arrays import NDArrayBool, NDArrayFloat
from records.choices import ReactiveRule


@dataclass(frozen=True)
class ReactiveTraffic:
    """Every traffic actor's future under each candidate of one scenario."""

    rule: ReactiveRule
    xy_m: NDArrayFloat  # (C, A, F, 2) box centre
    heading_rad: NDArrayFloat  # (C, A, F)
    valid: NDArrayBool  # (C, A, F) the actor's box exists at that step (only such boxes can collide)

    def __post_init__(self) -> None:
        c, a, f = self.valid.shape
        if self.xy_m.shape != (c, a, f, 2) or self.heading_rad.shape != (c, a, f):
            raise ValueError(
                f"ReactiveTraffic shapes disagree: xy {self.xy_m.shape}, heading "
                f"{self.heading_rad.shape}, valid {self.valid.shape}"
            )
