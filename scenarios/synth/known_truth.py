"""How often coupling shows: the share of scenarios whose futures differ between two couplings.

Two worlds written from the same seed and profile at different couplings share every scene, style
and history draw, and the choices drawn at t = 49 (see `decisions`); they differ only where an AV
partner answers the AV instead of deciding on its own. A scenario counts as coupling-sensitive when
some agent within `ACTOR_RADIUS_M` of the AV at t = 49 (the AV included) is more than `threshold_m`
apart between the two worlds at some future step within the horizon where both have it on the map.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from records.scenario import ACTOR_RADIUS_M
from scenarios.errors import ScenarioError
from scenarios.synth.rollout import SyntheticRollouts


@dataclass(frozen=True)
class CouplingShare:
    """Coupling-sensitive scenarios among those compared."""

    n_scenarios: int
    n_sensitive: int

    @property
    def share(self) -> float:
        """n_sensitive / n_scenarios (nan when none were compared)."""
        return self.n_sensitive / self.n_scenarios if self.n_scenarios else float("nan")


def coupling_sensitive_share(
    root_a: Path,
    root_b: Path,
    partition: str = "val",
    threshold_m: float = 1.0,
    horizon_steps: int = 60,
) -> CouplingShare:
    """Compare the regenerated futures of every `partition` scenario of two worlds of one seed."""
    a, b = SyntheticRollouts(root_a), SyntheticRollouts(root_b)
    if (a.manifest.seed, a.manifest.profile) != (b.manifest.seed, b.manifest.profile):
        raise ScenarioError(
            b.manifest.path,
            f"seed/profile {(b.manifest.seed, b.manifest.profile)} differ from "
            f"{a.manifest.path}'s {(a.manifest.seed, a.manifest.profile)}",
        )
    ids = sorted(i for i, (part, _) in a.manifest.scenarios.items() if part == partition)
    sensitive = 0
    for scenario_id in ids:
        xy49, xy_a, on_a = a.world_future(scenario_id)
        _, xy_b, on_b = b.world_future(scenario_id)
        near = np.hypot(*(xy49 - xy49[0]).T) <= ACTOR_RADIUS_M
        both = (on_a & on_b)[near, :horizon_steps]
        gap = np.hypot(*(xy_a - xy_b)[near, :horizon_steps].transpose(2, 0, 1))
        sensitive += bool(np.any(gap[both] > threshold_m))
    return CouplingShare(len(ids), sensitive)
