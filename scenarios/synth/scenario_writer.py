"""Write a simulated scene as an AV2 scenario parquet in av2's own table layout.

States are converted from the local frame to the synthetic city frame here, so maps and tracks
share one frame, as in AV2.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
from av2.datasets.motion_forecasting.data_schema import (
    ArgoverseScenario,
    ObjectState,
    ObjectType,
    Track,
    TrackCategory,
)
from av2.datasets.motion_forecasting.scenario_serialization import serialize_argoverse_scenario_parquet

from scenarios.synth.observation import RecordedTrack
from scenarios.synth.scene import Scene
from scenarios.synth.traffic import N_STEPS, SimResult

STEP_NS = 100_000_000
N_OBSERVED = 50


def to_city_frame(scene: Scene, sim: SimResult) -> SimResult:
    """The simulation's states rotated and translated into the city frame."""
    c, s = np.cos(scene.rotation_rad), np.sin(scene.rotation_rad)
    rot = np.array([[c, -s], [s, c]])
    return replace(
        sim,
        xy_m=sim.xy_m @ rot.T + scene.translation_m,
        heading_rad=np.mod(sim.heading_rad + scene.rotation_rad + np.pi, 2 * np.pi) - np.pi,
        velocity_mps=sim.velocity_mps @ rot.T,
    )


def build_scenario(
    scene: Scene,
    sim_city: SimResult,
    tracks: list[RecordedTrack],
    focal_id: str,
    scenario_id: str,
    rng: np.random.Generator,
) -> ArgoverseScenario:
    """The av2 record: one `Track` per recorded track plus the static objects."""
    kinds = [p.kind for p in scene.plans]
    xy = np.round(sim_city.xy_m, 4)
    heading = np.round(sim_city.heading_rad, 5)
    vel = np.round(sim_city.velocity_mps, 4)
    av2_tracks = []
    for track in tracks:
        a = track.agent
        states = [
            ObjectState(
                bool(t < N_OBSERVED),
                int(t),
                (float(xy[a, t, 0]), float(xy[a, t, 1])),
                float(heading[a, t]),
                (float(vel[a, t, 0]), float(vel[a, t, 1])),
            )
            for t in track.steps.tolist()
        ]
        av2_tracks.append(Track(track.track_id, states, ObjectType(kinds[a]), TrackCategory(track.category)))
    c, s = np.cos(scene.rotation_rad), np.sin(scene.rotation_rad)
    for k, obj in enumerate(scene.static_objects):
        x, y = np.round(np.array([[c, -s], [s, c]]) @ obj.xy_m + scene.translation_m, 4)
        start = int(rng.integers(0, 90))
        steps = range(start, int(rng.integers(start + 5, N_STEPS + 1)))
        states = [
            ObjectState(
                t < N_OBSERVED,
                t,
                (float(x), float(y)),
                round(obj.heading_rad + scene.rotation_rad, 5),
                (0.0, 0.0),
            )
            for t in steps
        ]
        av2_tracks.append(
            Track(f"static-{k}", states, ObjectType(obj.object_type), TrackCategory.TRACK_FRAGMENT)
        )
    start_ns = int(rng.integers(315_900_000, 316_500_000)) * 1_000_000_000
    slice_id = "-".join(f"{int(v):x}" for v in rng.integers(0, 2**31, 2))
    return ArgoverseScenario(
        scenario_id=scenario_id,
        timestamps_ns=start_ns + STEP_NS * np.arange(N_STEPS, dtype=np.int64),
        tracks=av2_tracks,
        focal_track_id=focal_id,
        city_name=scene.city,
        map_id=int(rng.integers(10_000, 99_999)),
        slice_id=slice_id,
    )


def scenario_frame(scenario: ArgoverseScenario) -> pd.DataFrame:
    """The table av2's `serialize_argoverse_scenario_parquet` writes, built in one pass.

    av2 builds one DataFrame per track column by column, which costs ~0.2 s per scenario under
    pandas 3; this builds the same columns (names, order, dtypes) at once. A test checks equality.
    """
    rows = [
        (
            s.observed,
            track.track_id,
            track.object_type.value,
            track.category.value,
            s.timestep,
            s.position[0],
            s.position[1],
            s.heading,
            s.velocity[0],
            s.velocity[1],
        )
        for track in scenario.tracks
        for s in track.object_states
    ]
    columns = list(zip(*rows, strict=True))
    frame = pd.DataFrame(
        {
            "observed": np.array(columns[0], dtype=bool),
            "track_id": pd.array(columns[1], dtype="str"),
            "object_type": pd.array(columns[2], dtype="str"),
            "object_category": np.array(columns[3], dtype=np.int64),
            "timestep": np.array(columns[4], dtype=np.int64),
            "position_x": np.array(columns[5], dtype=np.float64),
            "position_y": np.array(columns[6], dtype=np.float64),
            "heading": np.array(columns[7], dtype=np.float64),
            "velocity_x": np.array(columns[8], dtype=np.float64),
            "velocity_y": np.array(columns[9], dtype=np.float64),
        }
    )
    frame["scenario_id"] = scenario.scenario_id
    frame["start_timestamp"] = scenario.timestamps_ns[0]
    frame["end_timestamp"] = scenario.timestamps_ns[-1]
    frame["num_timestamps"] = len(scenario.timestamps_ns)
    frame["focal_track_id"] = scenario.focal_track_id
    frame["city"] = scenario.city_name
    if scenario.map_id is not None:
        frame["map_id"] = scenario.map_id
    if scenario.slice_id is not None:
        frame["slice_id"] = scenario.slice_id
    return frame


def write_scenario(path: Path, scenario: ArgoverseScenario, *, via_av2: bool = False) -> None:
    """Write `scenario_<id>.parquet`: av2's table layout, by default through the one-pass builder."""
    if path.name != f"scenario_{scenario.scenario_id}.parquet":
        raise ValueError(f"AV2 scenario files are named scenario_<id>.parquet, got {path.name}")
    if via_av2:
        serialize_argoverse_scenario_parquet(path, scenario)
    else:
        scenario_frame(scenario).to_parquet(path)
