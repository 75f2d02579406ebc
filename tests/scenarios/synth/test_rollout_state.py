"""The state at t = 49 kept beside a synthetic world: equal to its regeneration, reproducible, checked."""

from __future__ import annotations

import shutil
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from records.scenario import N_FUTURE_STEPS
from scenarios.av2_reader import load_scenario
from scenarios.errors import ScenarioError
from scenarios.synth import rollout_state as rs
from scenarios.synth.rollout import SyntheticRollouts
from scenarios.synth.world import write_synthetic_world


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("state")
    write_synthetic_world(root, 1, 3, 13, coupling=0.5, progress=False)
    return root


def _flat(obj: object, prefix: str = "") -> dict[str, object]:
    """Every leaf of a state (dataclasses and dicts opened), by dotted name."""
    if hasattr(obj, "__dataclass_fields__"):
        out: dict[str, object] = {}
        for f in fields(obj):  # type: ignore[arg-type]
            out |= _flat(getattr(obj, f.name), f"{prefix}{f.name}.")
        return out
    return {prefix.rstrip("."): obj}


def test_every_val_scenario_has_a_state_equal_to_its_regeneration(world: Path) -> None:
    rollouts = SyntheticRollouts(world, cache_size=0)
    for scenario_id, (partition, _) in rollouts.manifest.scenarios.items():
        path = rs.state_path(world, scenario_id)
        assert path.is_file() == (partition in rs.STATE_PARTITIONS)
        if not path.is_file():  # a training scene: regenerated on request
            assert rollouts.start_state(scenario_id).snapshot.tables.n > 1
            continue
        stored = _flat(rollouts.start_state(scenario_id))
        fresh = _flat(rollouts._regenerated(scenario_id))
        assert stored.keys() == fresh.keys() and len(stored) > 40
        for name, value in fresh.items():
            if isinstance(value, np.ndarray):
                assert np.array_equal(stored[name], value, equal_nan=value.dtype.kind == "f"), name
                assert np.asarray(stored[name]).dtype == value.dtype, name
            else:
                assert stored[name] == value, name


def test_state_files_are_byte_reproducible(world: Path, tmp_path: Path) -> None:
    again = tmp_path / "again"
    write_synthetic_world(again, 1, 3, 13, coupling=0.5, progress=False)
    names = sorted(p.name for p in (world / rs.STATE_DIR).iterdir())
    assert names == sorted(p.name for p in (again / rs.STATE_DIR).iterdir()) and len(names) == 3
    for name in names:
        assert (world / rs.STATE_DIR / name).read_bytes() == (again / rs.STATE_DIR / name).read_bytes()


def test_an_older_world_gets_its_states_added_without_touching_its_files(world: Path, tmp_path: Path) -> None:
    old = tmp_path / "old"
    shutil.copytree(world, old)
    shutil.rmtree(old / rs.STATE_DIR)
    files = {p: p.read_bytes() for p in old.rglob("*.*") if p.is_file()}
    summary = write_synthetic_world(old, 1, 3, 13, coupling=0.5, progress=False)
    assert summary.n_written == 0
    assert all(p.read_bytes() == b for p, b in files.items())
    for path in (world / rs.STATE_DIR).iterdir():
        assert (old / rs.STATE_DIR / path.name).read_bytes() == path.read_bytes()


def test_rollouts_without_state_files_regenerate_the_same_traffic(world: Path, tmp_path: Path) -> None:
    bare = tmp_path / "bare"
    shutil.copytree(world, bare)
    shutil.rmtree(bare / rs.STATE_DIR)
    for folder in sorted((world / "val").iterdir()):
        scenario = load_scenario(folder)
        xy = np.stack([scenario.future_xy_m[0], 0.5 * scenario.future_xy_m[0]])
        heading = np.zeros((2, N_FUTURE_STEPS))
        with_state = SyntheticRollouts(world).reactive_traffic(scenario, xy, heading)
        without = SyntheticRollouts(bare).reactive_traffic(scenario, xy, heading)
        assert np.array_equal(with_state.xy_m, without.xy_m)
        assert np.array_equal(with_state.valid, without.valid)


def test_a_state_of_another_scenario_or_format_is_refused_naming_the_file(
    world: Path, tmp_path: Path
) -> None:
    rollouts = SyntheticRollouts(world, cache_size=0)
    first, second = list(rollouts.manifest.scenarios)[:2]
    state = rollouts.start_state(first)
    path = tmp_path / "state.npz"
    rs.write_rollout_state(path, state, rollouts._key(first))
    with pytest.raises(ScenarioError, match="another scenario") as info:
        rs.read_rollout_state(path, rollouts._key(second))
    assert str(path) in str(info.value)
    path.write_bytes(path.read_bytes()[:200])
    with pytest.raises(ScenarioError, match="unreadable rollout state"):
        rs.read_rollout_state(path, rollouts._key(first))


def test_cache_size_must_not_be_negative(world: Path) -> None:
    with pytest.raises(ValueError, match="cache_size"):
        SyntheticRollouts(world, cache_size=-1)
