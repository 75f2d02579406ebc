"""Continue a written synthetic scenario's own simulation from t = 49, at evaluation time.

Evaluation reads AV2 files, not the generator; the world's manifest (`world.MANIFEST_NAME` at the
root: generator version, seed, coupling, profile, each scenario id's partition and index) lets
this module regenerate a scenario's scene, history and state at t = 49 deterministically, and check
the regeneration against the files (the AV's pose at t = 49, the selected track ids).

- `SyntheticRollouts.reactive_traffic`: the AV held to each candidate (projected onto its planned
  path as arc lengths; lateral offsets of a few metres are not simulated), every other agent
  driven by the world's rules with the world's own future draws, so that the AV held to its
  recorded trajectory reproduces the recorded future. Rule `synthetic_world`.
- `SyntheticRollouts.free_futures`: the AV follows the world's rules too and the choices not
  committed at t = 49 are drawn afresh per continuation: the simulator's own distribution of the
  future given the state at t = 49 (the recorded future is one draw of it).
Inputs and outputs are in the scenario's AV frame; actors are matched to the simulation's agents
by track id; `valid` is "the agent is on the map" (the simulator's truth, not the sensor's view).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from records.arrays import NDArrayBool, NDArrayFloat
from records.frame import AVFrame, wrap_angle_rad
from records.reactive import ReactiveTraffic
from records.scenario import N_FUTURE_STEPS, Scenario
from scenarios.errors import ScenarioError
from scenarios.synth import continuation as cont
from scenarios.synth import decisions as dec
from scenarios.synth import observation
from scenarios.synth.scene import Scene, compose_scene
from scenarios.synth.traffic import CURRENT_STEP, positions
from scenarios.synth.world import GENERATOR_VERSION, MANIFEST_NAME, scenario_key, scenario_streams

POSE_TOLERANCE_M = 0.01
_CACHE_SIZE = 8


def is_synthetic_world(av2_root: Path) -> bool:
    """Whether `av2_root` was written by `write_synthetic_world` (it holds the manifest)."""
    return (Path(av2_root) / MANIFEST_NAME).is_file()


@dataclass(frozen=True)
class Manifest:
    """The world-level settings and the scenario index of a synthetic world."""

    path: Path
    seed: int
    coupling: float
    profile: str
    scenarios: dict[str, tuple[str, int]]  # scenario id -> (partition, index)


def read_manifest(av2_root: Path) -> Manifest:
    """Parse and check `<root>/synth_world.json`; ScenarioError naming the file on any problem."""
    path = Path(av2_root) / MANIFEST_NAME
    if not path.is_file():
        raise ScenarioError(
            path,
            "missing synthetic-world manifest: this root was not written by "
            "write_synthetic_world (or by a version before manifests)",
        )
    try:
        raw = json.loads(path.read_text())
        version = raw["version"]
        if version != GENERATOR_VERSION:
            raise ScenarioError(
                path,
                f"manifest of generator version {version}; this code regenerates "
                f"version {GENERATOR_VERSION} worlds only (rewrite the world)",
            )
        scenarios = {str(k): (str(v["partition"]), int(v["index"])) for k, v in raw["scenarios"].items()}
        manifest = Manifest(path, int(raw["seed"]), float(raw["coupling"]), str(raw["profile"]), scenarios)
    except ScenarioError:
        raise
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise ScenarioError(
            path, f"unreadable synthetic-world manifest ({type(exc).__name__}: {exc})"
        ) from exc
    if not 0.0 <= manifest.coupling <= 1.0:
        raise ScenarioError(path, f"coupling {manifest.coupling} outside [0, 1]")
    return manifest


@dataclass(frozen=True)
class _Regenerated:
    scene: Scene
    snapshot: cont.Snapshot
    world_choices: dec.Decisions  # the world's own future draw (batch 1)
    agent_of_track: dict[str, int]
    key: bytes


class SyntheticRollouts:
    """Reactive rollouts and free continuations for the scenarios of one synthetic world."""

    def __init__(self, av2_root: Path) -> None:
        self.root = Path(av2_root)
        self.manifest = read_manifest(self.root)
        self._cache: dict[str, _Regenerated] = {}

    def _regenerate(self, scenario_id: str) -> _Regenerated:
        if scenario_id in self._cache:
            return self._cache[scenario_id]
        m = self.manifest
        if scenario_id not in m.scenarios:
            raise ScenarioError(m.path, f"scenario {scenario_id!r} is not in the synthetic-world manifest")
        partition, index = m.scenarios[scenario_id]
        rng, future_rng = scenario_streams(m.seed, partition, index)
        scene = compose_scene(rng, m.profile)
        snapshot, choices, sim = cont.world_run(list(scene.plans), scene.network, m.coupling, rng, future_rng)
        tracks, _ = observation.record_tracks(sim, observation.focal_candidates(scene.plans), rng)
        agent_of_track = {t.track_id: t.agent for t in tracks}
        regen = _Regenerated(scene, snapshot, choices, agent_of_track, scenario_key(m.seed, partition, index))
        if len(self._cache) >= _CACHE_SIZE:
            self._cache.pop(next(iter(self._cache)))
        self._cache[scenario_id] = regen
        return regen

    def world_future(self, scenario_id: str) -> tuple[NDArrayFloat, NDArrayFloat, NDArrayBool]:
        """The world's own run of every agent, local frame: xy at t = 49 (N, 2), future (N, 60, 2), on map."""
        regen = self._regenerate(scenario_id)
        tables = regen.snapshot.tables
        s_m, v_mps = cont.run_future(regen.snapshot, regen.world_choices)
        xy, _, _ = positions(tables, s_m[0], v_mps[0])
        xy49, _, _ = positions(
            tables, regen.snapshot.history_s_m[:, -1:], regen.snapshot.history_v_mps[:, -1:]
        )
        return xy49[:, 0], xy, cont.on_map(tables, s_m[0])

    def _checked(self, scenario: Scenario) -> tuple[_Regenerated, list[int], AVFrame, NDArrayFloat]:
        """(regenerated world, agent of each traffic actor, AV frame, local->city rotation)."""
        regen = self._regenerate(scenario.scenario_id)
        scene = regen.scene
        c, s = np.cos(scene.rotation_rad), np.sin(scene.rotation_rad)
        rot = np.array([[c, -s], [s, c]])
        frame = AVFrame(np.asarray(scenario.av_origin_city_m, float), float(scenario.av_heading_city_rad))
        xy49, _, _ = positions(
            regen.snapshot.tables, regen.snapshot.history_s_m[:, -1:], regen.snapshot.history_v_mps[:, -1:]
        )
        av_city = xy49[0, 0] @ rot.T + scene.translation_m
        off_m = float(np.hypot(*(av_city - frame.origin_city_m)))
        if off_m > POSE_TOLERANCE_M:
            raise ScenarioError(
                self.manifest.path,
                f"scenario {scenario.scenario_id!r}: the regenerated AV "
                f"is {off_m:.3f} m from the file's AV at t = {CURRENT_STEP}; the manifest does "
                "not describe these files",
            )
        missing = [t for t in scenario.track_ids[1:] if t not in regen.agent_of_track]
        if missing:
            raise ScenarioError(
                self.manifest.path,
                f"scenario {scenario.scenario_id!r}: track ids "
                f"{missing[:3]} are not in the regenerated world",
            )
        return regen, [regen.agent_of_track[t] for t in scenario.track_ids[1:]], frame, rot

    def _to_av_frame(
        self,
        regen: _Regenerated,
        frame: AVFrame,
        rot: NDArrayFloat,
        s_m: NDArrayFloat,
        v_mps: NDArrayFloat,
        agents: list[int],
    ) -> tuple[NDArrayFloat, NDArrayFloat, NDArrayBool]:
        tables = regen.snapshot.tables
        xy, heading, _ = positions(tables, s_m, v_mps)  # (B, N, F, 2), (B, N, F)
        valid = cont.on_map(tables, s_m)
        idx = np.asarray(agents, dtype=int)
        xy_city = xy[:, idx] @ rot.T + regen.scene.translation_m
        heading_av = wrap_angle_rad(heading[:, idx] + regen.scene.rotation_rad - frame.heading_city_rad)
        return frame.points_to_av(xy_city), heading_av, valid[:, idx]

    def reactive_traffic(
        self, scenario: Scenario, av_xy_m: NDArrayFloat, av_heading_rad: NDArrayFloat
    ) -> ReactiveTraffic:
        """Traffic (C, A, 60) answering each candidate (C, 60, 2) held as the AV; AV frame in and out.

        `av_heading_rad` (C, 60) is checked for shape only: in this world the AV's heading moves nobody.
        """
        av_xy_m = np.asarray(av_xy_m, dtype=float)
        c = av_xy_m.shape[0] if av_xy_m.ndim == 3 else -1
        if av_xy_m.shape != (c, N_FUTURE_STEPS, 2) or np.shape(av_heading_rad) != (c, N_FUTURE_STEPS):
            raise ValueError(
                f"candidates must be (C, {N_FUTURE_STEPS}, 2) positions and (C, {N_FUTURE_STEPS}) "
                f"headings, got {av_xy_m.shape} and {np.shape(av_heading_rad)}"
            )
        regen, agents, frame, rot = self._checked(scenario)
        snapshot = regen.snapshot
        local = (frame.points_to_city(av_xy_m) - regen.scene.translation_m) @ rot
        av_path = regen.scene.plans[0].path_m
        av_s = cont.project_onto_path(av_path, local, float(snapshot.state.s_m[0, 0]))
        s_m, v_mps = cont.run_future(snapshot, regen.world_choices.repeat(c), av_s)
        xy, heading, valid = self._to_av_frame(regen, frame, rot, s_m, v_mps, agents)
        return ReactiveTraffic("synthetic_world", xy, heading, valid)

    def free_futures(
        self, scenario: Scenario, n_draws: int, seed: int
    ) -> tuple[NDArrayFloat, NDArrayFloat, NDArrayBool]:
        """D free continuations of the AV (index 0) and every traffic actor, in `track_ids` order.

        Returns xy (D, N, 60, 2), heading (D, N, 60), valid (D, N, 60). The draws depend on
        (seed, scenario) only, so two scenarios given one seed still draw independently.
        """
        if n_draws < 1 or seed < 0:
            raise ValueError(f"n_draws must be >= 1 and seed >= 0, got {n_draws} and {seed}")
        regen, agents, frame, rot = self._checked(scenario)
        words = np.frombuffer(hashlib.sha256(regen.key + b"/free").digest(), dtype=np.uint32)
        rng = np.random.default_rng([int(seed), *words.tolist()])
        choices = cont.future_decisions(regen.snapshot, self.manifest.coupling, rng, n_draws)
        s_m, v_mps = cont.run_future(regen.snapshot, choices)
        return self._to_av_frame(regen, frame, rot, s_m, v_mps, [0, *agents])
