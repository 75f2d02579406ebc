"""The synthetic world's manifest: written with the world, required and checked by the rollouts."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from scenarios.av2_reader import load_scenario
from scenarios.errors import ScenarioError
from scenarios.synth.rollout import SyntheticRollouts, is_synthetic_world
from scenarios.synth.world import MANIFEST_NAME, scenario_id_for, write_synthetic_world


@pytest.fixture(scope="module")
def small_world(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("manifest")
    write_synthetic_world(root, 1, 2, 5, coupling=0.5, progress=False)
    return root


def test_manifest_lists_every_scenario(small_world: Path) -> None:
    raw = json.loads((small_world / MANIFEST_NAME).read_text())
    assert raw["seed"] == 5 and raw["coupling"] == 0.5 and raw["profile"] == "default"
    assert raw["scenarios"][scenario_id_for(5, "val", 1)] == {"partition": "val", "index": 1}
    assert len(raw["scenarios"]) == 3
    folders = {p.name for part in ("train", "val") for p in (small_world / part).iterdir()}
    assert set(raw["scenarios"]) == folders


def test_a_world_of_other_settings_in_the_same_folder_is_refused(small_world: Path) -> None:
    with pytest.raises(ValueError, match=MANIFEST_NAME):
        write_synthetic_world(small_world, 1, 2, 6, coupling=0.5, progress=False)
    write_synthetic_world(small_world, 1, 2, 5, coupling=0.5, progress=False)  # the same world resumes


def test_missing_manifest_is_named(tmp_path: Path) -> None:
    assert not is_synthetic_world(tmp_path)
    with pytest.raises(ScenarioError, match=MANIFEST_NAME):
        SyntheticRollouts(tmp_path)
    (tmp_path / MANIFEST_NAME).write_text("{not json")
    with pytest.raises(ScenarioError, match="unreadable"):
        SyntheticRollouts(tmp_path)


def _copy_with(small_world: Path, tmp_path: Path, **changes: object) -> tuple[Path, Path]:
    raw = json.loads((small_world / MANIFEST_NAME).read_text())
    raw.update(changes)
    (tmp_path / MANIFEST_NAME).write_text(json.dumps(raw))
    folder = small_world / "val" / scenario_id_for(5, "val", 0)
    return tmp_path, folder


def test_unknown_scenario_and_inconsistent_manifest_are_named(small_world: Path, tmp_path: Path) -> None:
    scenario = load_scenario(small_world / "val" / scenario_id_for(5, "val", 0))
    candidate = (scenario.future_xy_m[:1], scenario.future_heading_rad[:1])

    root, _ = _copy_with(small_world, tmp_path, scenarios={})
    with pytest.raises(ScenarioError, match=f"{MANIFEST_NAME}.*not in the synthetic-world manifest"):
        SyntheticRollouts(root).reactive_traffic(scenario, *candidate)

    root, _ = _copy_with(small_world, tmp_path, seed=6)
    raw = json.loads((root / MANIFEST_NAME).read_text())
    raw["scenarios"] = {scenario.scenario_id: {"partition": "val", "index": 0}}
    (root / MANIFEST_NAME).write_text(json.dumps(raw))
    with pytest.raises(ScenarioError, match="does not describe these files"):
        SyntheticRollouts(root).free_futures(scenario, 2, 0)

    root, _ = _copy_with(small_world, tmp_path, version=1)
    with pytest.raises(ScenarioError, match="generator version 1"):
        SyntheticRollouts(root)


def test_free_futures_shapes_and_frames(small_world: Path) -> None:
    scenario = load_scenario(small_world / "val" / scenario_id_for(5, "val", 0))
    rollouts = SyntheticRollouts(small_world)
    xy, heading, valid = rollouts.free_futures(scenario, 5, 1)
    assert xy.shape == (5, scenario.n_agents, 60, 2) and heading.shape == valid.shape == (
        5,
        scenario.n_agents,
        60,
    )
    # the AV starts at the AV-frame origin heading 0: its first future step is a short hop along +x
    assert np.all(np.abs(xy[:, 0, 0, 1]) < 0.5) and np.all(xy[:, 0, 0, 0] > -0.1)
    again = rollouts.free_futures(scenario, 5, 1)
    assert np.array_equal(again[0], xy)
