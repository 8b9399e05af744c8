"""Waypoint-history jitter (``--policy.waypoint_jitter_m`` / ``_rad``): the history seen from a nearby pose."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from lerobot_emma import schema
from lerobot_emma.geometry import se2_compose, se2_relative
from lerobot_emma.policies.emma.configuration_emma import EmmaConfig
from lerobot_emma.policies.emma.modeling_emma import offset_waypoints
from lerobot_emma.policies.emma.processor_emma import WAYPOINT_MEAN, WAYPOINT_STD
from lerobot_emma.waypoints import waypoint_history
from tests.policy.test_policy_emma import collate, make_all
from tests.policy.tiny import N_FRAMES, tiny_config


def test_offset_history_is_the_history_expressed_at_the_offset_pose() -> None:
    rng = np.random.default_rng(7)
    poses = np.cumsum(rng.normal(0.0, [0.1, 0.1, 0.3], size=(60, 3)), axis=0)
    here = poses[-1]
    history = waypoint_history(poses)[-1]  # (K_h, 3) in the frame at `here`
    world = se2_compose(here, history)
    offsets = np.array([[0.07, -0.03, 0.4], [-0.2, 0.1, -3.0]])
    mean = torch.randn(1, history.size, dtype=torch.float64)
    std = torch.rand(1, history.size, dtype=torch.float64) + 0.5
    normalized = ((torch.from_numpy(history.reshape(1, -1)) - mean) / std).expand(2, -1)
    got = offset_waypoints(normalized, mean.expand(2, -1), std.expand(2, -1), torch.from_numpy(offsets))
    for row, offset in enumerate(offsets):
        expected = se2_relative(se2_compose(here, offset), world)
        np.testing.assert_allclose((got[row] * std[0] + mean[0]).numpy().reshape(-1, 3), expected, atol=1e-9)


def _outputs(policy, pre, batch) -> torch.Tensor:
    torch.manual_seed(1)
    return policy.model(pre(copy.deepcopy(batch)))["nav"]


def test_the_model_jitters_the_history_only_in_training(tiny_dataset):
    root, _ = tiny_dataset
    policy, pre, _, dataset = make_all(root, tiny_config(waypoint_jitter_m=0.05, waypoint_jitter_rad=0.15))
    batch = collate(dataset, [2, N_FRAMES - 2, N_FRAMES + 2])  # human and robot frames
    plain = copy.deepcopy(policy)
    plain.config.waypoint_jitter_m = plain.config.waypoint_jitter_rad = 0.0
    policy.train(), plain.train()
    assert not torch.allclose(_outputs(policy, pre, batch), _outputs(plain, pre, batch))
    policy.eval(), plain.eval()
    torch.testing.assert_close(_outputs(policy, pre, batch), _outputs(plain, pre, batch), rtol=0, atol=0)


def test_the_preprocessor_gives_the_statistics_that_undo_the_history_normalization(tiny_dataset):
    root, _ = tiny_dataset
    _, pre, _, dataset = make_all(root, tiny_config())
    batch = collate(dataset, [3, N_FRAMES + 3])
    raw = batch[schema.OBS_WAYPOINTS].clone()
    out = pre(copy.deepcopy(batch))
    torch.testing.assert_close(out[schema.OBS_WAYPOINTS] * out[WAYPOINT_STD] + out[WAYPOINT_MEAN], raw)


def test_the_jitter_must_not_be_negative() -> None:
    with pytest.raises(ValueError, match="waypoint_jitter_m and waypoint_jitter_rad must be >= 0"):
        EmmaConfig(waypoint_jitter_rad=-0.1)
