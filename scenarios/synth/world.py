"""Write a whole synthetic AV2 world: `<out>/{train,val}/<id>/scenario_<id>.parquet` + map archive.

Each scenario is drawn from its own random streams derived from (seed, partition, index), so a
scenario's files depend on nothing else (same seed -> byte-identical files, any worker count): the
scene, its history and the sensor model from one stream, the choices drawn at t = 49 for the
future from a second (`scenario_streams`). `<out>/synth_world.json` (`MANIFEST_NAME`) records the
generator version, seed, coupling, profile and each scenario id's partition and index, so that
`scenarios.synth.rollout` can regenerate a scenario's state at t = 49 from the files' root; the
state of every val scenario is kept beside the world too (`<out>/synth_state/<id>.npz`,
`rollout_state`), so rollouts need not regenerate it.
Scenarios are written into `<out>/.partial/` and renamed into place, so a killed run leaves no
half-written scenario folder and a rerun skips the complete ones.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import uuid
from collections import Counter
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_all_start_methods, get_context
from pathlib import Path

import numpy as np

from records.scenario import ACTOR_RADIUS_M, MAX_TRAFFIC_ACTORS
from scenarios.synth import observation, scenario_writer
from scenarios.synth.continuation import world_run
from scenarios.synth.map_writer import write_map_archive
from scenarios.synth.rollout_state import STATE_PARTITIONS, state_of, state_path, write_rollout_state
from scenarios.synth.scene import PROFILES, compose_scene

PARTITIONS = ("train", "val")
GENERATOR_VERSION = 2  # 2: choices not committed by t = 49 are drawn at t = 49; responsive gap acceptance
MANIFEST_NAME = "synth_world.json"
DYNAMIC_KINDS = ("vehicle", "pedestrian", "cyclist", "motorcyclist", "bus")


@dataclass(frozen=True)
class ScenarioStats:
    """What one generated scenario contributed to the summary."""

    partition: str
    scenario_id: str
    layout: str
    written: bool
    future_pairs: int  # selected traffic actor/time pairs after t = 49
    future_observed: int  # of which observed


@dataclass(frozen=True)
class SynthSummary:
    """Counts of a `write_synthetic_world` run; availability is measured on the scenarios written now."""

    out_dir: Path
    seed: int
    coupling: float
    counts_by_partition: tuple[tuple[str, int], ...]
    counts_by_layout: tuple[tuple[str, int], ...]
    n_written: int
    n_skipped: int
    future_availability: float  # observed share of future traffic actor/time pairs; nan if none written

    def count(self, partition: str) -> int:
        """Scenarios in one partition."""
        return dict(self.counts_by_partition).get(partition, 0)


def scenario_key(seed: int, partition: str, index: int) -> bytes:
    """32 bytes that name one scenario of a world."""
    return hashlib.sha256(f"pairing-synth/{seed}/{partition}/{index}".encode()).digest()


def scenario_id_for(seed: int, partition: str, index: int) -> str:
    """A uuid-like scenario id derived from seed, partition and index."""
    return str(uuid.UUID(bytes=scenario_key(seed, partition, index)[:16], version=4))


def scenario_streams(
    seed: int, partition: str, index: int
) -> tuple[np.random.Generator, np.random.Generator]:
    """(scene/history/sensor stream, future-choices stream) of one scenario."""
    key = scenario_key(seed, partition, index)
    future_key = hashlib.sha256(key + b"/future").digest()
    return (
        np.random.default_rng(np.frombuffer(key, dtype=np.uint32)),
        np.random.default_rng(np.frombuffer(future_key, dtype=np.uint32)),
    )


def manifest_entry(seed: int, coupling: float, profile: str) -> dict:
    """The world-level keys of the manifest (everything but the scenario list)."""
    return {
        "generator": "scenarios.synth",
        "version": GENERATOR_VERSION,
        "seed": seed,
        "coupling": coupling,
        "profile": profile,
    }


def _write_manifest(
    out_dir: Path, seed: int, coupling: float, profile: str, n_train: int, n_val: int
) -> None:
    """Add this run's scenarios to `<out>/synth_world.json`; a manifest of other settings is an error."""
    path = out_dir / MANIFEST_NAME
    head = manifest_entry(seed, coupling, profile)
    scenarios: dict[str, dict] = {}
    if path.is_file():
        try:
            old = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise ValueError(f"{path}: unreadable synthetic-world manifest ({exc})") from exc
        old_head = {k: old.get(k) for k in head}
        if old_head != head:
            raise ValueError(
                f"{path}: this folder holds a synthetic world written with {old_head}, not {head}; "
                "write the new world into another folder"
            )
        scenarios = dict(old.get("scenarios", {}))
    for partition, n in (("train", n_train), ("val", n_val)):
        for index in range(n):
            scenarios[scenario_id_for(seed, partition, index)] = {"partition": partition, "index": index}
    tmp = path.with_suffix(f".tmp-{os.getpid()}")
    tmp.write_text(json.dumps({**head, "scenarios": dict(sorted(scenarios.items()))}, indent=1))
    os.replace(tmp, path)


def _future_counts(
    tracks: list[observation.RecordedTrack], kinds: list[str], xy_m: np.ndarray
) -> tuple[int, int]:
    """Observed/total future pairs over the actors a reader selects (seen at t = 49, <= 100 m, nearest 48)."""
    present = [
        t
        for t in tracks
        if t.agent != 0 and kinds[t.agent] in DYNAMIC_KINDS and np.any(t.steps == observation.CURRENT_STEP)
    ]
    dist = [
        float(np.hypot(*(xy_m[t.agent, observation.CURRENT_STEP] - xy_m[0, observation.CURRENT_STEP])))
        for t in present
    ]
    chosen = [
        t for d, t in sorted(zip(dist, present, strict=True), key=lambda p: p[0]) if d <= ACTOR_RADIUS_M
    ][:MAX_TRAFFIC_ACTORS]
    observed = sum(int(np.sum(t.steps > observation.CURRENT_STEP)) for t in chosen)
    return 60 * len(chosen), observed


def generate_scenario(
    out_dir: Path, seed: int, partition: str, index: int, coupling: float, profile: str = "default"
) -> ScenarioStats:
    """Generate and write one scenario folder (skipped when it is already complete)."""
    scenario_id = scenario_id_for(seed, partition, index)
    rng, future_rng = scenario_streams(seed, partition, index)
    scene = compose_scene(rng, profile)
    final = out_dir / partition / scenario_id
    parquet_name = f"scenario_{scenario_id}.parquet"
    map_name = f"log_map_archive_{scenario_id}.json"
    state_file = state_path(out_dir, scenario_id) if partition in STATE_PARTITIONS else None
    complete = (final / parquet_name).is_file() and (final / map_name).is_file()
    if complete and (state_file is None or state_file.is_file()):
        return ScenarioStats(partition, scenario_id, scene.layout, False, 0, 0)
    snapshot, choices, sim = world_run(list(scene.plans), scene.network, coupling, rng, future_rng)
    tracks, focal_id = observation.record_tracks(sim, observation.focal_candidates(scene.plans), rng)
    if state_file is not None:
        # the state first: a scenario folder in place implies its state (a world of an older
        # version gets the missing state files added, its scenario files untouched)
        state = state_of(scene, snapshot, choices, tracks)
        write_rollout_state(state_file, state, scenario_key(seed, partition, index))
    if complete:
        return ScenarioStats(partition, scenario_id, scene.layout, False, 0, 0)
    sim_city = scenario_writer.to_city_frame(scene, sim)
    scenario = scenario_writer.build_scenario(scene, sim_city, tracks, focal_id, scenario_id, rng)
    network_city = scene.network.transformed(scene.rotation_rad, scene.translation_m)

    partial = out_dir / ".partial" / f"{partition}-{scenario_id}-{os.getpid()}"
    if partial.exists():
        shutil.rmtree(partial)
    partial.mkdir(parents=True)
    scenario_writer.write_scenario(partial / parquet_name, scenario)
    write_map_archive(partial / map_name, network_city)
    if final.exists():  # an incomplete folder from an older layout of the run
        shutil.rmtree(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    os.replace(partial, final)
    pairs, observed = _future_counts(tracks, [p.kind for p in scene.plans], sim.xy_m)
    return ScenarioStats(partition, scenario_id, scene.layout, True, pairs, observed)


def _generate_many(args: tuple[Path, int, str, list[int], float, str]) -> list[ScenarioStats]:
    out_dir, seed, partition, indices, coupling, profile = args
    return [generate_scenario(out_dir, seed, partition, i, coupling, profile) for i in indices]


def _single_threaded_worker() -> None:
    """Keep each pool worker on one core: Arrow's own thread pools would oversubscribe the pool's cores."""
    import pyarrow as pa

    pa.set_cpu_count(1)
    pa.set_io_thread_count(1)


def chunk_size(n_scenarios: int, workers: int, max_chunk: int = 25) -> int:
    """Scenarios per pool task: at least 4 tasks per worker so the last tasks do not leave a core idle."""
    return max(1, min(max_chunk, -(-n_scenarios // (4 * workers))))


def write_synthetic_world(
    out_dir: Path,
    n_train: int,
    n_val: int,
    seed: int,
    coupling: float = 1.0,
    workers: int = 1,
    progress: bool = True,
    profile: str = "default",
) -> SynthSummary:
    """Write `n_train` + `n_val` synthetic scenarios in the AV2 layout; deterministic by `seed`, resumable.

    `profile` picks the scene composer's profile (`scene.PROFILES`).
    """
    if n_train < 0 or n_val < 0:
        raise ValueError(f"scenario counts must be >= 0, got train={n_train} val={n_val}")
    if not 0.0 <= coupling <= 1.0:
        raise ValueError(f"coupling must lie in [0, 1], got {coupling}")
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if profile not in PROFILES:
        raise ValueError(f"profile must be one of {', '.join(PROFILES)}, got {profile!r}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    _write_manifest(out_dir, seed, coupling, profile, n_train, n_val)
    shutil.rmtree(out_dir / ".partial", ignore_errors=True)  # leftovers of a killed run
    chunk = chunk_size(n_train + n_val, workers)
    jobs = [
        (out_dir, seed, partition, list(range(start, min(start + chunk, n))), coupling, profile)
        for partition, n in (("train", n_train), ("val", n_val))
        for start in range(0, n, chunk)
    ]
    stats: list[ScenarioStats] = []
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n_train + n_val, desc="synth", unit="scenario")
    if workers == 1:
        results: Iterator[list[ScenarioStats]] = map(_generate_many, jobs)
        pool = None
    else:
        # fork: workers only run numpy/pandas code, and scripts need no __main__ guard
        method = "fork" if "fork" in get_all_start_methods() else "spawn"
        pool = ProcessPoolExecutor(
            max_workers=workers, mp_context=get_context(method), initializer=_single_threaded_worker
        )
        results = pool.map(_generate_many, jobs)
    try:
        for batch in results:
            stats.extend(batch)
            if bar is not None:
                bar.update(len(batch))
    finally:
        if pool is not None:
            pool.shutdown()
        if bar is not None:
            bar.close()
    shutil.rmtree(out_dir / ".partial", ignore_errors=True)
    pairs = sum(s.future_pairs for s in stats)
    observed = sum(s.future_observed for s in stats)
    return SynthSummary(
        out_dir=out_dir,
        seed=seed,
        coupling=coupling,
        counts_by_partition=tuple(sorted(Counter(s.partition for s in stats).items())),
        counts_by_layout=tuple(sorted(Counter(s.layout for s in stats).items())),
        n_written=sum(s.written for s in stats),
        n_skipped=sum(not s.written for s in stats),
        future_availability=observed / pairs if pairs else float("nan"),
    )
