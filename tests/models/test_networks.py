"""Networks: output shapes, exact constant-velocity mode 0, padding invariance."""

import numpy as np
import pytest
import torch

from models.config import TrainConfig
from models.features import collate, featurize
from models.networks import build_predictor, count_parameters
from tests.models.scenario_factory import make_scenario, make_scenarios

KINDS = ["joint", "marginal"]


@pytest.fixture(scope="module")
def config():
    return TrainConfig()


def _model(kind, config, seed=0):
    torch.manual_seed(seed)
    return build_predictor(kind, config).eval()


@pytest.mark.parametrize("kind", KINDS)
def test_output_shapes(kind, config):
    batch = collate([featurize(s) for s in make_scenarios(3, seed=1)])
    n_batch, n_agents = batch["agent_mask"].shape
    with torch.no_grad():
        out = _model(kind, config)(batch)
    assert out.trajectories_m.shape == (n_batch, 6, n_agents, 60, 2)
    expected_logits = (n_batch, 6) if kind == "joint" else (n_batch, n_agents, 6)
    assert out.logits.shape == expected_logits
    assert torch.isfinite(out.trajectories_m).all() and torch.isfinite(out.logits).all()


@pytest.mark.parametrize("kind", KINDS)
def test_mode_zero_is_constant_velocity_to_the_bit(kind, config):
    scenarios = make_scenarios(3, seed=2)
    batch = collate([featurize(s) for s in scenarios])
    model = _model(kind, config).train()  # training mode too: mode 0 is never learned
    out = model(batch)
    for b, scenario in enumerate(scenarios):
        n = scenario.n_agents
        last = scenario.history_valid.shape[1] - 1 - np.argmax(scenario.history_valid[:, ::-1], axis=1)
        rows = np.arange(n)
        elapsed_s = (np.arange(1, 61)[None, :] + (49 - last)[:, None]) * 0.1
        xy, velocity = scenario.history_xy_m[rows, last], scenario.history_velocity_mps[rows, last]
        expected = xy[:, None] + velocity[:, None] * elapsed_s[..., None]
        mode0 = out.trajectories_m[b, 0, :n].detach().numpy()
        assert np.array_equal(mode0, expected.astype(np.float32))
    out.trajectories_m[:, 0].sum().backward()
    assert all(p.grad is None or not p.grad.any() for p in model.parameters())  # mode 0 has no parameters
    assert (out.trajectories_m[:, 1:] != out.trajectories_m[:, :1]).any()


@pytest.mark.parametrize("kind", KINDS)
def test_padding_agents_and_polylines_never_change_real_outputs(kind, config):
    small = featurize(make_scenario(11, n_traffic=2, n_lanes=1, n_crosswalks=0))
    large = featurize(make_scenario(12, n_traffic=7, n_lanes=4, n_crosswalks=2))
    model = _model(kind, config)
    with torch.no_grad():
        alone = model(collate([small]))
        padded = model(collate([small, large]))
    n = small.n_agents
    torch.testing.assert_close(padded.trajectories_m[0, :, :n], alone.trajectories_m[0], rtol=1e-5, atol=1e-5)
    if kind == "joint":
        torch.testing.assert_close(padded.logits[0], alone.logits[0], rtol=1e-5, atol=1e-5)
    else:
        torch.testing.assert_close(padded.logits[0, :n], alone.logits[0], rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("kind", KINDS)
def test_real_outputs_depend_on_other_agents(kind, config):
    """Guard for the padding test: the encoder really mixes agents, so masking is what protects them."""
    scenario = make_scenario(13, n_traffic=3)
    features = featurize(scenario)
    batch = collate([features])
    moved = {key: value.clone() for key, value in batch.items()}
    moved["history"][0, 3, :, :2] += 0.5
    model = _model(kind, config)
    with torch.no_grad():
        base = model(batch).trajectories_m[0, 1:, 0]
        changed = model(moved).trajectories_m[0, 1:, 0]
    assert not torch.allclose(base, changed)


def test_unknown_kind_raises(config):
    with pytest.raises(ValueError, match="banana"):
        build_predictor("banana", config)


def test_count_parameters_counts_trainable_only(config):
    model = build_predictor("joint", config)
    total = count_parameters(model)
    model.scene_logit_head.requires_grad_(False)
    assert count_parameters(model) == total - sum(p.numel() for p in model.scene_logit_head.parameters())
