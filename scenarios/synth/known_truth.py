"""How often coupling shows: the share of scenarios whose futures differ between two couplings.

Two worlds written from the same seed and profile at different couplings share every scene, style
and history draw, and the choices drawn at t = 49 (see `decisions`); they differ only where an AV
partner answers the AV instead of deciding on its own. A scenario counts as coupling-sensitive when
some agent within `ACTOR_RADIUS_M` of the AV at t = 49 (the AV included) is more than `threshold_m`
apart between the two worlds at some future step within the horizon where both have it on the map.

`coupling_sensitive_share` compares two written worlds (through their manifests, as the rollouts
regenerate them); `generated_coupling_share` regenerates the same scenarios from (seed, profile)
without writing files, for sizing a world before writing it. Both use `futures_differ`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from records.arrays import NDArrayBool, NDArrayFloat
from records.scenario import ACTOR_RADIUS_M
from scenarios.errors import ScenarioError
from scenarios.synth.continuation import world_run
from scenarios.synth.rollout import SyntheticRollouts
from scenarios.synth.scene import compose_scene
from scenarios.synth.traffic import CURRENT_STEP
from scenarios.synth.world import scenario_id_for, scenario_streams

Future = tuple[NDArrayFloat, NDArrayFloat, NDArrayBool]  # xy at t = 49 (N, 2), future (N, 60, 2), on map


@dataclass(frozen=True)
class CouplingShare:
    """Coupling-sensitive scenarios among those compared."""

    n_scenarios: int
    n_sensitive: int
    sensitive_ids: tuple[str, ...] = ()  # the coupling-sensitive scenario ids, sorted

    @property
    def share(self) -> float:
        """n_sensitive / n_scenarios (nan when none were compared)."""
        return self.n_sensitive / self.n_scenarios if self.n_scenarios else float("nan")


def futures_differ(a: Future, b: Future, threshold_m: float = 1.0, horizon_steps: int = 60) -> bool:
    """Whether an agent near the AV at t = 49 is > `threshold_m` apart in the two futures (both on map)."""
    xy49, xy_a, on_a = a
    _, xy_b, on_b = b
    near = np.hypot(*(xy49 - xy49[0]).T) <= ACTOR_RADIUS_M
    both = (on_a & on_b)[near, :horizon_steps]
    gap = np.hypot(*(xy_a - xy_b)[near, :horizon_steps].transpose(2, 0, 1))
    return bool(np.any(gap[both] > threshold_m))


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
    sensitive = [
        i for i in ids if futures_differ(a.world_future(i), b.world_future(i), threshold_m, horizon_steps)
    ]
    return CouplingShare(len(ids), len(sensitive), tuple(sensitive))


def generated_future(seed: int, partition: str, index: int, profile: str, coupling: float) -> Future:
    """One scenario's world run at `coupling`, regenerated from its streams (as `write_synthetic_world`)."""
    rng, future_rng = scenario_streams(seed, partition, index)
    scene = compose_scene(rng, profile)
    _, _, sim = world_run(list(scene.plans), scene.network, coupling, rng, future_rng)
    return sim.xy_m[:, CURRENT_STEP], sim.xy_m[:, CURRENT_STEP + 1 :], sim.on_map[:, CURRENT_STEP + 1 :]


def generated_coupling_share(
    seed: int,
    n_scenarios: int,
    profile: str = "default",
    couplings: tuple[float, float] = (0.0, 1.0),
    partition: str = "val",
    threshold_m: float = 1.0,
    horizon_steps: int = 60,
) -> CouplingShare:
    """`coupling_sensitive_share` of the first `n_scenarios` of a partition, without writing the worlds."""
    sensitive = []
    for index in range(n_scenarios):
        a, b = (generated_future(seed, partition, index, profile, c) for c in couplings)
        if futures_differ(a, b, threshold_m, horizon_steps):
            sensitive.append(scenario_id_for(seed, partition, index))
    return CouplingShare(n_scenarios, len(sensitive), tuple(sorted(sensitive)))
