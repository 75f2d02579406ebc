"""Continue a written synthetic scenario's own simulation from t = 49, at evaluation time.

Evaluation reads AV2 files, not the generator; the world's manifest (`world.MANIFEST_NAME` at the
root: generator version, seed, coupling, profile, each scenario id's partition and index) names
each scenario's state at t = 49, which the world writer keeps beside the files
(`rollout_state`: `<root>/synth_state/<id>.npz`, read in ~2 ms) and which is regenerated
deterministically where a world has none (~25 ms). Either is checked against the files (the AV's
pose at t = 49, the selected track ids).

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
from scenarios.synth import observation
from scenarios.synth.rollout_state import RolloutState, read_rollout_state, state_of, state_path
from scenarios.synth.scene import compose_scene
from scenarios.synth.traffic import CURRENT_STEP, poses, positions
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


class SyntheticRollouts:
    """Reactive rollouts and free continuations for the scenarios of one synthetic world."""

    def __init__(self, av2_root: Path, cache_size: int = _CACHE_SIZE) -> None:
        """`cache_size`: how many scenarios' states to keep in memory (0: read every time)."""
        if cache_size < 0:
            raise ValueError(f"cache_size must be >= 0, got {cache_size}")
        self.root = Path(av2_root)
        self.manifest = read_manifest(self.root)
        self.cache_size = cache_size
        self._cache: dict[str, RolloutState] = {}

    def _key(self, scenario_id: str) -> bytes:
        m = self.manifest
        if scenario_id not in m.scenarios:
            raise ScenarioError(m.path, f"scenario {scenario_id!r} is not in the synthetic-world manifest")
        partition, index = m.scenarios[scenario_id]
        return scenario_key(m.seed, partition, index)

    def start_state(self, scenario_id: str) -> RolloutState:
        """The scenario's state at t = 49: read from beside the world, or regenerated where absent."""
        if scenario_id in self._cache:
            return self._cache[scenario_id]
        key = self._key(scenario_id)
        path = state_path(self.root, scenario_id)
        state = read_rollout_state(path, key) if path.is_file() else self._regenerated(scenario_id)
        if self.cache_size:
            if len(self._cache) >= self.cache_size:
                self._cache.pop(next(iter(self._cache)))
            self._cache[scenario_id] = state
        return state

    def _regenerated(self, scenario_id: str) -> RolloutState:
        """The state rebuilt from the manifest as the world writer built it (a world without state files)."""
        m = self.manifest
        partition, index = m.scenarios[scenario_id]
        rng, future_rng = scenario_streams(m.seed, partition, index)
        scene = compose_scene(rng, m.profile)
        snapshot, choices, sim = cont.world_run(list(scene.plans), scene.network, m.coupling, rng, future_rng)
        tracks, _ = observation.record_tracks(sim, observation.focal_candidates(scene.plans), rng)
        return state_of(scene, snapshot, choices, tracks)

    def world_future(self, scenario_id: str) -> tuple[NDArrayFloat, NDArrayFloat, NDArrayBool]:
        """The world's own run of every agent, local frame: xy at t = 49 (N, 2), future (N, 60, 2), on map."""
        start = self.start_state(scenario_id)
        tables = start.snapshot.tables
        s_m, v_mps = cont.run_future(start.snapshot, start.world_choices)
        xy, _, _ = positions(tables, s_m[0], v_mps[0])
        xy49, _, _ = positions(
            tables, start.snapshot.history_s_m[:, -1:], start.snapshot.history_v_mps[:, -1:]
        )
        return xy49[:, 0], xy, cont.on_map(tables, s_m[0])

    def _checked(self, scenario: Scenario) -> tuple[RolloutState, list[int], AVFrame, NDArrayFloat]:
        """(the state at t = 49, agent of each traffic actor, AV frame, local->city rotation)."""
        start = self.start_state(scenario.scenario_id)
        c, s = np.cos(start.rotation_rad), np.sin(start.rotation_rad)
        rot = np.array([[c, -s], [s, c]])
        frame = AVFrame(np.asarray(scenario.av_origin_city_m, float), float(scenario.av_heading_city_rad))
        xy49, _, _ = positions(
            start.snapshot.tables, start.snapshot.history_s_m[:, -1:], start.snapshot.history_v_mps[:, -1:]
        )
        av_city = xy49[0, 0] @ rot.T + start.translation_m
        off_m = float(np.hypot(*(av_city - frame.origin_city_m)))
        if off_m > POSE_TOLERANCE_M:
            raise ScenarioError(
                self.manifest.path,
                f"scenario {scenario.scenario_id!r}: the simulated AV "
                f"is {off_m:.3f} m from the file's AV at t = {CURRENT_STEP}; the manifest does "
                "not describe these files (or the world's synth_state is stale)",
            )
        missing = [t for t in scenario.track_ids[1:] if t not in start.agent_of_track]
        if missing:
            raise ScenarioError(
                self.manifest.path,
                f"scenario {scenario.scenario_id!r}: track ids {missing[:3]} are not in the simulated world",
            )
        return start, [start.agent_of_track[t] for t in scenario.track_ids[1:]], frame, rot

    def _to_av_frame(
        self,
        start: RolloutState,
        frame: AVFrame,
        rot: NDArrayFloat,
        s_m: NDArrayFloat,
        v_mps: NDArrayFloat,
        agents: list[int],
    ) -> tuple[NDArrayFloat, NDArrayFloat, NDArrayBool]:
        tables = start.snapshot.tables
        idx = np.asarray(agents, dtype=int)
        s_agents = s_m[:, idx]
        xy, heading = poses(tables, s_agents, idx)  # (B, A, F, 2), (B, A, F)
        valid = cont.on_map(tables, s_agents, idx)
        xy_city = xy @ rot.T + start.translation_m
        heading_av = wrap_angle_rad(heading + start.rotation_rad - frame.heading_city_rad)
        return frame.points_to_av(xy_city), heading_av, valid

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
        start, agents, frame, rot = self._checked(scenario)
        snapshot = start.snapshot
        # Candidates on routes that share their first stretch are often the very same trajectory,
        # and others hold the AV to the same arc lengths: a point's projection depends on that point
        # only and a continuation on its own held AV only, so each distinct trajectory is projected
        # once and each distinct held AV rolled out once.
        paths, path_of = np.unique(av_xy_m.reshape(c, -1), axis=0, return_inverse=True)
        local = (frame.points_to_city(paths.reshape(-1, N_FUTURE_STEPS, 2)) - start.translation_m) @ rot
        av_s = cont.project_onto_path(start.av_path_m, local, float(snapshot.state.s_m[0, 0]))
        held, held_of = np.unique(av_s, axis=0, return_inverse=True)
        s_m, v_mps = cont.run_future(snapshot, start.world_choices.repeat(len(held)), held)
        xy, heading, valid = self._to_av_frame(start, frame, rot, s_m, v_mps, agents)
        rows = held_of.reshape(-1)[path_of.reshape(-1)]
        return ReactiveTraffic("synthetic_world", xy[rows], heading[rows], valid[rows])

    def free_futures(
        self, scenario: Scenario, n_draws: int, seed: int
    ) -> tuple[NDArrayFloat, NDArrayFloat, NDArrayBool]:
        """D free continuations of the AV (index 0) and every traffic actor, in `track_ids` order.

        Returns xy (D, N, 60, 2), heading (D, N, 60), valid (D, N, 60). The draws depend on
        (seed, scenario) only, so two scenarios given one seed still draw independently.
        """
        if n_draws < 1 or seed < 0:
            raise ValueError(f"n_draws must be >= 1 and seed >= 0, got {n_draws} and {seed}")
        start, agents, frame, rot = self._checked(scenario)
        key = self._key(scenario.scenario_id)
        words = np.frombuffer(hashlib.sha256(key + b"/free").digest(), dtype=np.uint32)
        rng = np.random.default_rng([int(seed), *words.tolist()])
        choices = cont.future_decisions(start.snapshot, self.manifest.coupling, rng, n_draws)
        s_m, v_mps = cont.run_future(start.snapshot, choices)
        return self._to_av_frame(start, frame, rot, s_m, v_mps, [0, *agents])
