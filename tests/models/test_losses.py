"""Losses: a hand computation on a tiny scene, group-balancing fallbacks, mode 0 and regression."""

import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from models.losses import (
    group_balanced_mean,
    group_balanced_scene_ade,
    joint_loss,
    marginal_loss,
    per_agent_ade,
    validation_min_ade,
)

T = 60


def _tiny_scene():
    """B=1, 6 modes, agents: AV, traffic 1, traffic 2, a padded agent; offsets constant over time.

    AV offset in mode m: (m + 1, 0) m; traffic 1: (0, 0.5 (m + 1)); traffic 2: (3, 4) * (6 - m) / 6.
    Traffic 1 has only its first 10 steps valid, and its invalid steps carry a huge error that must
    be ignored; the padded agent has a huge error everywhere.
    """
    target = torch.randn(1, 4, T, 2)
    offsets = torch.zeros(1, 6, 4, T, 2)
    for m in range(6):
        offsets[0, m, 0, :, 0] = m + 1
        offsets[0, m, 1, :, 1] = 0.5 * (m + 1)
        offsets[0, m, 2, :, 0] = 3 * (6 - m) / 6
        offsets[0, m, 2, :, 1] = 4 * (6 - m) / 6
    offsets[0, :, 1, 10:, :] = 1000.0
    offsets[0, :, 3] = 1000.0
    pred = target[:, None] + offsets
    mask = torch.ones(1, 4, T, dtype=torch.bool)
    mask[0, 1, 10:] = False
    agent_mask = torch.tensor([[True, True, True, False]])
    return pred, target, mask, agent_mask


def _hand_errors():
    av = [m + 1 for m in range(6)]
    traffic1 = [0.5 * (m + 1) for m in range(6)]
    traffic2 = [5 * (6 - m) / 6 for m in range(6)]
    return [0.5 * av[m] + 0.5 * (traffic1[m] + traffic2[m]) / 2 for m in range(6)]


def test_group_balanced_scene_ade_matches_hand_computation():
    pred, target, mask, agent_mask = _tiny_scene()
    errors = group_balanced_scene_ade(pred, target, mask, agent_mask)
    torch.testing.assert_close(errors[0], torch.tensor(_hand_errors()), rtol=1e-5, atol=1e-5)


def test_joint_loss_matches_hand_computation():
    pred, target, mask, agent_mask = _tiny_scene()
    logits = torch.tensor([[0.3, -0.2, 0.1, 0.0, 0.5, -1.0]])
    terms = joint_loss(pred, logits, target, mask, agent_mask, temperature_m=1.0)
    errors = _hand_errors()
    weights = [math.exp(-e) for e in errors]
    soft = [w / sum(weights) for w in weights]
    log_z = math.log(sum(math.exp(v) for v in logits[0].tolist()))
    ce = -sum(t * (v - log_z) for t, v in zip(soft, logits[0].tolist(), strict=True))
    regression = min(errors[1:])
    assert terms.classification.item() == pytest.approx(ce, rel=1e-5)
    assert terms.regression.item() == pytest.approx(regression, rel=1e-5)
    assert terms.total.item() == pytest.approx(ce + regression, rel=1e-5)


def test_marginal_loss_matches_hand_computation():
    pred, target, mask, agent_mask = _tiny_scene()
    logits = torch.randn(1, 4, 6)
    terms = marginal_loss(pred, logits, target, mask, agent_mask, temperature_m=2.0)
    per_agent_errors = {
        0: [m + 1 for m in range(6)],
        1: [0.5 * (m + 1) for m in range(6)],
        2: [5 * (6 - m) / 6 for m in range(6)],
    }

    def ce(agent):
        weights = [math.exp(-e / 2.0) for e in per_agent_errors[agent]]
        soft = [w / sum(weights) for w in weights]
        values = logits[0, agent].tolist()
        log_z = math.log(sum(math.exp(v) for v in values))
        return -sum(t * (v - log_z) for t, v in zip(soft, values, strict=True))

    def balance(values):
        return 0.5 * values[0] + 0.5 * (values[1] + values[2]) / 2

    assert terms.classification.item() == pytest.approx(balance([ce(a) for a in range(3)]), rel=1e-5)
    best = [min(per_agent_errors[a][1:]) for a in range(3)]
    assert terms.regression.item() == pytest.approx(balance(best), rel=1e-5)


@pytest.mark.parametrize(
    "loss_fn, logit_shape", [(joint_loss, (1, 6)), (marginal_loss, (1, 4, 6))], ids=["joint", "marginal"]
)
def test_mode_zero_gets_no_regression_but_stays_in_classification(loss_fn, logit_shape):
    pred, target, mask, agent_mask = _tiny_scene()
    logits = torch.linspace(-1.0, 1.0, 6).expand(logit_shape)  # not uniform: CE then depends on the target
    pred = pred.clone().requires_grad_(True)
    terms = loss_fn(pred, logits, target, mask, agent_mask)
    terms.regression.backward()
    assert not pred.grad[:, 0].any()
    assert pred.grad[:, 1:].any()

    exact_mode0 = pred.detach().clone()
    exact_mode0[:, 0] = target[:, None].expand(-1, 1, -1, -1, -1)[:, 0]  # mode 0 now perfect
    moved = loss_fn(exact_mode0, logits, target, mask, agent_mask)
    assert moved.regression.item() == pytest.approx(terms.regression.item())
    assert moved.classification.item() != pytest.approx(terms.classification.item())


def test_fallbacks_av_only_and_traffic_only():
    per_agent = torch.tensor([[2.0, 4.0, 6.0], [2.0, 4.0, 6.0], [2.0, 4.0, 6.0], [2.0, 4.0, 6.0]])
    valid = torch.tensor(
        [[True, True, True], [True, False, False], [False, True, True], [False, False, False]]
    )
    balanced = group_balanced_mean(per_agent, valid)
    torch.testing.assert_close(balanced, torch.tensor([0.5 * 2 + 0.5 * 5, 2.0, 5.0, 0.0]))


def test_scene_without_targets_contributes_nothing():
    pred, target, mask, agent_mask = _tiny_scene()
    empty_mask = torch.zeros_like(mask)
    both_pred = torch.cat([pred, pred])
    both_target = torch.cat([target, target])
    both_mask = torch.cat([mask, empty_mask])
    both_agents = torch.cat([agent_mask, agent_mask])
    logits = torch.zeros(2, 6)
    single = joint_loss(pred, logits[:1], target, mask, agent_mask)
    double = joint_loss(both_pred, logits, both_target, both_mask, both_agents)
    assert double.total.item() == pytest.approx(single.total.item())


@settings(max_examples=25, deadline=None)
@given(st.integers(1, 6), st.integers(0, 1000))
def test_balanced_mean_is_invariant_to_traffic_order_and_counts(n_traffic, seed):
    """Duplicating every traffic actor leaves the scene error unchanged: many actors weigh no more."""
    generator = torch.Generator().manual_seed(seed)
    per_agent = torch.rand(2, 3, 1 + n_traffic, generator=generator)
    valid = torch.rand(2, 1 + n_traffic, generator=generator) > 0.3
    base = group_balanced_mean(per_agent, valid)
    shuffled_traffic = 1 + torch.randperm(n_traffic, generator=generator)
    permutation = torch.cat([torch.zeros(1, dtype=torch.long), shuffled_traffic])
    torch.testing.assert_close(group_balanced_mean(per_agent[..., permutation], valid[:, permutation]), base)
    doubled = torch.cat([per_agent, per_agent[..., 1:]], dim=-1)
    doubled_valid = torch.cat([valid, valid[:, 1:]], dim=-1)
    torch.testing.assert_close(group_balanced_mean(doubled, doubled_valid), base)


def test_per_agent_ade_ignores_invalid_steps():
    pred, target, mask, agent_mask = _tiny_scene()
    ade, valid = per_agent_ade(pred, target, mask, agent_mask)
    assert valid[0].tolist() == [True, True, True, False]
    torch.testing.assert_close(ade[0, :, 1], torch.tensor([0.5 * (m + 1) for m in range(6)]))
    assert torch.all(ade[0, :, 3] == 0)


def test_validation_min_ade_by_kind():
    pred, target, mask, agent_mask = _tiny_scene()
    joint, keep = validation_min_ade("joint", pred, target, mask, agent_mask)
    assert keep.tolist() == [True]
    assert joint.item() == pytest.approx(min(_hand_errors()), rel=1e-5)
    marginal, _ = validation_min_ade("marginal", pred, target, mask, agent_mask)
    assert marginal.item() == pytest.approx(0.5 * 1 + 0.5 * (0.5 + 5 / 6) / 2, rel=1e-5)
    with pytest.raises(ValueError):
        validation_min_ade("banana", pred, target, mask, agent_mask)
