"""The synthetic world: real AV2 files, determinism, resumability, availability, strata, interaction."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from av2.datasets.motion_forecasting.scenario_serialization import (
    _convert_tracks_to_tabular_format,
    load_argoverse_scenario_parquet,
)
from av2.map.map_api import ArgoverseStaticMap
from hypothesis import given, settings
from hypothesis import strategies as st

from scenarios.synth import continuation
from scenarios.synth import scene as scene_module
from scenarios.synth.world import (
    SynthSummary,
    chunk_size,
    generate_scenario,
    scenario_id_for,
    write_synthetic_world,
)

N_TRAIN, N_VAL, SEED = 16, 8, 11


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, SynthSummary]:
    out = tmp_path_factory.mktemp("synth")
    return out, write_synthetic_world(out, N_TRAIN, N_VAL, SEED, progress=False)


def _folders(out: Path) -> list[Path]:
    return sorted(p for part in ("train", "val") for p in (out / part).iterdir())


def test_layout_and_counts(world: tuple[Path, SynthSummary]) -> None:
    out, summary = world
    assert summary.count("train") == N_TRAIN and summary.count("val") == N_VAL
    assert sum(n for _, n in summary.counts_by_layout) == N_TRAIN + N_VAL
    assert not (out / ".partial").exists()
    for folder in _folders(out):
        assert (folder / f"scenario_{folder.name}.parquet").is_file()
        assert (folder / f"log_map_archive_{folder.name}.json").is_file()


def test_files_load_through_av2(world: tuple[Path, SynthSummary]) -> None:
    out, _ = world
    for folder in _folders(out)[:8]:
        scenario = load_argoverse_scenario_parquet(folder / f"scenario_{folder.name}.parquet")
        static_map = ArgoverseStaticMap.from_json(folder / f"log_map_archive_{folder.name}.json")
        assert scenario.scenario_id == folder.name
        ids = {t.track_id for t in scenario.tracks}
        assert "AV" in ids and scenario.focal_track_id in ids
        av = next(t for t in scenario.tracks if t.track_id == "AV")
        assert [s.timestep for s in av.object_states] == list(range(110))
        assert len(static_map.get_scenario_lane_segment_ids()) > 10
        assert len(scenario.timestamps_ns) == 110
        assert np.allclose(np.diff(scenario.timestamps_ns), 1e8)


def test_frame_equals_av2_serializer_and_round_trips(world: tuple[Path, SynthSummary]) -> None:
    out, _ = world
    folder = _folders(out)[0]
    loaded = load_argoverse_scenario_parquet(folder / f"scenario_{folder.name}.parquet")
    written = pd.read_parquet(folder / f"scenario_{folder.name}.parquet")
    reference = _convert_tracks_to_tabular_format(loaded.tracks)
    key = ["track_id", "timestep"]
    ours = written[reference.columns].sort_values(key).reset_index(drop=True)
    ref = reference.sort_values(key).reset_index(drop=True)
    pd.testing.assert_frame_equal(ours, ref, check_dtype=False)
    # serialize -> load -> equal tracks, through av2's own serializer too
    from scenarios.synth.scenario_writer import write_scenario

    again = out / "roundtrip" / f"scenario_{loaded.scenario_id}.parquet"
    again.parent.mkdir()
    write_scenario(again, loaded, via_av2=True)
    reloaded = load_argoverse_scenario_parquet(again)
    by_id = {t.track_id: t for t in reloaded.tracks}
    assert all(by_id[t.track_id] == t for t in loaded.tracks)
    shutil.rmtree(again.parent)


def test_same_seed_same_bytes_and_resume(world: tuple[Path, SynthSummary], tmp_path: Path) -> None:
    out, _ = world
    second = write_synthetic_world(tmp_path, 6, 2, SEED, progress=False, workers=2)
    assert second.n_written == 8
    for folder in _folders(tmp_path):
        original = out / folder.parent.name / folder.name
        for f in folder.iterdir():
            assert f.read_bytes() == (original / f.name).read_bytes()
    victim = _folders(tmp_path)[3]
    before = {f.name: f.read_bytes() for f in victim.iterdir()}
    shutil.rmtree(victim)
    resumed = write_synthetic_world(tmp_path, 6, 2, SEED, progress=False)
    assert resumed.n_written == 1 and resumed.n_skipped == 7
    assert {f.name: f.read_bytes() for f in victim.iterdir()} == before


def test_different_seed_different_world(tmp_path: Path) -> None:
    assert scenario_id_for(1, "train", 0) != scenario_id_for(2, "train", 0)
    assert scenario_id_for(1, "train", 0) != scenario_id_for(1, "val", 0)
    a = generate_scenario(tmp_path, 1, "train", 0, 1.0)
    assert a.written and not generate_scenario(tmp_path, 1, "train", 0, 1.0).written


def test_future_availability_about_seventy_percent(world: tuple[Path, SynthSummary]) -> None:
    _, summary = world
    assert 0.6 <= summary.future_availability <= 0.8


def test_all_six_strata_occur(tmp_path: Path) -> None:
    strata = pytest.importorskip("scenarios.strata")
    reader = pytest.importorskip("scenarios.av2_reader")
    write_synthetic_world(tmp_path, 80, 0, 3, progress=False, workers=2)
    found = {strata.classify_stratum(reader.load_scenario(folder)) for folder in _folders_train(tmp_path)}
    assert found == set(strata.Stratum)


def _folders_train(out: Path) -> list[Path]:
    return sorted((out / "train").iterdir())


def _cross_decisions(coupling: float, n_scenes: int) -> tuple[np.ndarray, np.ndarray]:
    """(AV goes, other yields) over every AV conflict in `n_scenes` junction scenes."""
    rng = np.random.default_rng(5)
    av_goes, yields = [], []
    while len(av_goes) < 150 and n_scenes > 0:
        scene = scene_module.compose_scene(rng)
        if scene.variant != "conflict":
            continue
        n_scenes -= 1
        sim = continuation.simulate(list(scene.plans), scene.network, coupling, rng)
        av_goes.extend(sim.av_goes[sim.av_conflict])
        yields.extend(sim.yields_to_av[sim.av_conflict])
    return np.array(av_goes), np.array(yields)


def test_coupling_ties_cross_traffic_to_the_av() -> None:
    goes_1, yields_1 = _cross_decisions(1.0, 30)
    goes_0, yields_0 = _cross_decisions(0.0, 30)
    assert np.all(goes_1 == yields_1)  # full coupling: the other party answers the AV's choice
    # without coupling both parties decide on their own: some conflicts end with both going or both waiting
    assert np.sum(goes_0 != yields_0) >= 3
    assert goes_1.mean() > 0.1 and goes_1.mean() < 0.9


def test_yielding_shows_in_the_trajectories() -> None:
    """Same scene and draws, a partner told to give way to the AV never gets further than told to go.

    (Compared counterfactually: with choices drawn at t = 49, a pooled speed-drop comparison across
    scenes mixes in every other interaction of the partner.)
    """
    from scenarios.synth import decisions

    rng = np.random.default_rng(9)
    held_back = []
    for _ in range(40):
        scene = scene_module.compose_scene(rng)
        if scene.variant != "conflict":
            continue
        snap = continuation.run_history(list(scene.plans), scene.network, 0.0, rng)
        base = continuation.future_decisions(snap, 0.0, np.random.default_rng(3))
        for p in np.flatnonzero(snap.tables.c_av & ~snap.committed[0]):
            partner = snap.tables.ci[p]
            y = np.repeat(base.yields, 2, axis=0)
            y[0, p], y[1, p] = True, False
            s, _ = continuation.run_future(snap, decisions.Decisions(y, np.zeros_like(y)))
            held_back.append(s[1, partner, -1] - s[0, partner, -1])
    assert len(held_back) > 10
    assert min(held_back) > -0.01 and max(held_back) > 1.0


def test_bad_arguments_are_rejected(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="coupling"):
        write_synthetic_world(tmp_path, 1, 0, 0, coupling=1.5, progress=False)
    with pytest.raises(ValueError, match="counts"):
        write_synthetic_world(tmp_path, -1, 0, 0, progress=False)


@settings(max_examples=60, deadline=None)
@given(n_scenarios=st.integers(0, 5_000), workers=st.integers(1, 16))
def test_chunks_keep_every_worker_busy(n_scenarios: int, workers: int) -> None:
    """A pool task holds 1..25 scenarios, and >= 4 tasks per worker wherever 25-scenario tasks allow."""
    chunk = chunk_size(n_scenarios, workers)
    assert 1 <= chunk <= 25
    n_tasks = -(-n_scenarios // chunk)
    if n_scenarios >= 4 * workers:
        assert n_tasks >= min(4 * workers, -(-n_scenarios // 25))
