"""The navigation head's two parametrisations: future base poses (EMMA) and base velocities (the Mobile ALOHA
baseline's action, ``--policy.navigation_target=velocity``)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lerobot_emma import schema
from lerobot_emma.policies.emma.modeling_emma import decode_commands, navigation_poses
from lerobot_emma.policies.emma.processor_emma import DECODE_MEAN, DECODE_STD
from lerobot_emma.policies.emma.targets import FLAG_BASE
from tests.policy.test_policy_emma import collate, make_all
from tests.policy.tiny import N_FRAMES, tiny_config

S = schema.ACTION_SLICES


def test_a_velocity_chunk_integrates_to_poses_that_execute_as_those_velocities() -> None:
    rng = np.random.default_rng(0)
    b, k, fps = 2, 12, 30
    velocities = torch.from_numpy(rng.uniform(-1.5, 1.5, (b, k, 2)))
    mean = torch.from_numpy(rng.normal(size=(b, len(schema.ACTION_NAMES))))
    std = torch.from_numpy(rng.uniform(0.5, 2.0, (b, len(schema.ACTION_NAMES))))
    cut = S["base_command"]
    normalized = (velocities - mean[:, None, cut]) / std[:, None, cut]
    poses = navigation_poses(normalized, mean, std, "velocity", fps)
    heading = torch.cumsum(velocities[..., 1], dim=1) / fps
    torch.testing.assert_close(poses[..., 2], heading)
    commands = decode_commands(np.zeros((b, k, 14)), poses.numpy(), np.ones((b, k)), np.zeros((b, 14)), fps, False)
    np.testing.assert_allclose(commands[..., 14:], velocities.numpy(), atol=1e-9)
    pose_cut = S["base_pose"]
    as_poses = navigation_poses(normalized[..., :1].expand(b, k, 3), mean, std, "poses", fps)
    torch.testing.assert_close(
        as_poses, normalized[..., :1].expand(b, k, 3) * std[:, None, pose_cut] + mean[:, None, pose_cut]
    )


def test_velocity_target_learns_the_base_commands_and_executes_its_prediction(tiny_dataset) -> None:
    root, _ = tiny_dataset
    policy, pre, _, dataset = make_all(root, tiny_config(navigation_target="velocity", use_phase_modulation=False))
    assert policy.model.nav_head[-1].out_features == 2
    batch = pre(collate(dataset, [0, 5, N_FRAMES + 5]))
    losses, active, _ = policy.per_head_losses(batch)
    pred, targets = policy.model(batch)["nav"], batch[schema.ACTION]
    mask = targets[..., FLAG_BASE : FLAG_BASE + 1]
    expected = ((pred - targets[..., S["base_command"]]).abs() * mask).sum(dim=(1, 2)) / (2 * mask.sum(dim=(1, 2)))
    torch.testing.assert_close(losses["nav"][:2], expected[:2])  # the human samples: valid base
    assert active["nav"].tolist() == [1.0, 1.0, 0.0]  # the static robot sample: navigation masked
    obs = pre({key: v for key, v in collate(dataset, [N_FRAMES + 5]).items() if key.startswith("observation.")})
    mean, std = obs[DECODE_MEAN][0, S["base_command"]], obs[DECODE_STD][0, S["base_command"]]
    command = torch.tensor([0.4, -0.2])
    with torch.no_grad():
        policy.model.nav_head[-1].weight.zero_()
        policy.model.nav_head[-1].bias.copy_((command - mean) / std)
    policy.reset()
    chunk = policy.predict_action_chunk(obs)[0]
    torch.testing.assert_close(chunk[:, 14:], command.expand(chunk.shape[0], 2), atol=1e-5, rtol=0)


def test_navigation_target_options_are_checked() -> None:
    with pytest.raises(ValueError, match="navigation_target must be one of"):
        tiny_config(navigation_target="twist")
    with pytest.raises(ValueError, match="transfer_ego_yaw_rad .* needs navigation_target=poses"):
        tiny_config(navigation_target="velocity", transfer_inputs="shared", transfer_ego_yaw_rad=0.2)
