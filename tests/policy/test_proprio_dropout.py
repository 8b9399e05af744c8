"""Proprioception dropout (``--policy.proprio_dropout``): hidden state tokens in training, all of them at inference."""

from __future__ import annotations

import copy

import pytest
import torch

from lerobot_emma import schema
from lerobot_emma.policies.emma.configuration_emma import EmmaConfig
from tests.policy.test_policy_emma import collate, make_all
from tests.policy.tiny import N_FRAMES, tiny_config


def _outputs(policy, pre, batch) -> torch.Tensor:
    torch.manual_seed(1)  # the same dropout draw for both calls
    return policy.model(pre(copy.deepcopy(batch)))["joints"]


def test_a_hidden_state_cannot_change_the_output_and_inference_always_reads_it(tiny_dataset):
    root, _ = tiny_dataset
    policy, pre, _, dataset = make_all(root, tiny_config(proprio_dropout=0.999999))
    batch = collate(dataset, [N_FRAMES + 2, 2 * N_FRAMES - 2])  # robot frames
    moved = copy.deepcopy(batch)
    moved[schema.OBS_STATE] += 0.5
    moved[schema.OBS_EE_POS] += 0.1
    policy.train()  # dropout draws all but surely hide every sample's proprioception
    torch.testing.assert_close(_outputs(policy, pre, moved), _outputs(policy, pre, batch), rtol=0, atol=1e-6)
    policy.eval()
    assert not torch.allclose(_outputs(policy, pre, moved), _outputs(policy, pre, batch))


def test_dropout_hides_about_its_fraction_of_the_samples(tiny_dataset):
    root, _ = tiny_dataset
    policy, pre, _, dataset = make_all(root, tiny_config(proprio_dropout=0.5))
    rows = [N_FRAMES + 2] * 400
    batch, moved = collate(dataset, rows), collate(dataset, rows)
    moved[schema.OBS_STATE] += 0.5
    policy.train()
    same = (_outputs(policy, pre, moved) - _outputs(policy, pre, batch)).abs().amax(dim=(1, 2)) < 1e-6
    assert 0.4 < float(same.float().mean()) < 0.6


def test_proprio_dropout_must_be_a_probability_below_one() -> None:
    for bad in (-0.1, 1.0):
        with pytest.raises(ValueError, match="proprio_dropout must be in"):
            EmmaConfig(proprio_dropout=bad)
