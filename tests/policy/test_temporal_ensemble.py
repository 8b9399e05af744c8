"""``--policy.temporal_ensemble_coeff``: re-plan every step and execute ACT's weighted mean of the chunks."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata
from lerobot.policies.factory import make_policy

from tests.policy.tiny import REPO_ID, tiny_config


def test_ensembled_command_is_the_weighted_mean_of_every_chunk_for_the_step(
    tiny_dataset: tuple[Path, list[dict[str, np.ndarray]]], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Chunk t (planned at step t) commands the value t at every step: at step t the policy executes
    sum_i w_i * i / sum_i w_i over the chunks 0..t, w_i = exp(-coeff * i) with i = 0 the oldest (ACT's rule)."""
    coeff = 0.5
    config = tiny_config(n_action_steps=1, temporal_ensemble_coeff=coeff)
    policy = make_policy(config, ds_meta=LeRobotDatasetMetadata(REPO_ID, root=tiny_dataset[0]))
    chunk = policy.config.chunk_size
    planned = []

    def predict(batch: dict) -> torch.Tensor:
        planned.append(len(planned))
        return torch.full((2, chunk, 16), float(planned[-1]))

    monkeypatch.setattr(policy, "predict_action_chunk", predict)
    policy.reset()
    for step in range(chunk):
        command = policy.select_action({})
        weights = [math.exp(-coeff * i) for i in range(step + 1)]
        expected = sum(w * i for i, w in enumerate(weights)) / sum(weights)
        assert command.shape == (2, 16)
        torch.testing.assert_close(command, torch.full((2, 16), expected))
    assert planned == list(range(chunk))  # one plan per step
    policy.reset()  # a new episode starts a new ensemble
    torch.testing.assert_close(policy.select_action({}), torch.full((2, 16), float(chunk)))


def test_temporal_ensemble_needs_one_action_step() -> None:
    with pytest.raises(ValueError, match="n_action_steps=1"):
        tiny_config(n_action_steps=4, temporal_ensemble_coeff=0.01)
