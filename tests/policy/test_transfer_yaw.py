"""Turned navigation pass (``--policy.transfer_ego_yaw_rad``): the ego view and the path turned together."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import torch

from lerobot_emma import schema
from lerobot_emma.aria.camera_models import PinholeCamera
from lerobot_emma.geometry import se2_relative
from lerobot_emma.images import horizontal_shift, yaw_shift_pixels
from lerobot_emma.policies.emma.configuration_emma import EmmaConfig
from lerobot_emma.policies.emma.modeling_emma import HUMAN, turn_nav_targets
from tests.policy.test_policy_emma import collate, make_all
from tests.policy.tiny import N_FRAMES, tiny_config

S = schema.ACTION_SLICES


def test_the_shift_is_where_the_turned_camera_sees_what_was_ahead() -> None:
    camera = PinholeCamera.from_fov(64, 64, 90.0)
    for yaw in (0.1, -0.3, 0.6):
        ahead = np.array([math.sin(yaw), 0.0, math.cos(yaw)])  # straight ahead before, in the camera turned left by yaw
        u = camera.project(ahead)[0]
        assert float(yaw_shift_pixels(torch.tensor(yaw), 64, 90.0)) == pytest.approx(u - camera.cx)


def test_horizontal_shift_moves_columns_right_and_replicates_the_edge() -> None:
    images = torch.arange(2 * 3 * 4 * 6, dtype=torch.float32).reshape(2, 3, 4, 6)
    out = horizontal_shift(images, torch.tensor([2.0, -1.0]))
    torch.testing.assert_close(out[0, ..., 2:], images[0, ..., :-2])
    torch.testing.assert_close(out[0, ..., :2], images[0, ..., :1].expand(-1, -1, 2))
    torch.testing.assert_close(out[1, ..., :-1], images[1, ..., 1:])
    torch.testing.assert_close(out[1, ..., -1], images[1, ..., -1])
    half = horizontal_shift(images, torch.tensor([0.5, 0.0]))
    torch.testing.assert_close(half[0, ..., 1:], (images[0, ..., 1:] + images[0, ..., :-1]) / 2)
    torch.testing.assert_close(half[1], images[1])
    with pytest.raises(ValueError, match=r"pixels must have shape \(2,\)"):
        horizontal_shift(images, torch.zeros(3))


def test_turned_targets_are_the_path_seen_from_the_turned_frame() -> None:
    rng = np.random.default_rng(4)
    k, width = 5, len(schema.ACTION_NAMES)
    raw = torch.from_numpy(rng.normal(size=(2, k, width)))
    raw[..., S["base_pose"].start + 2] = torch.from_numpy(rng.uniform(-2.0, 2.0, size=(2, k)))
    mean = torch.from_numpy(rng.normal(size=(2, width)))
    std = torch.from_numpy(rng.uniform(0.5, 2.0, size=(2, width)))
    yaw = torch.tensor([0.3, -0.2], dtype=torch.float64)
    got = turn_nav_targets((raw - mean[:, None]) / std[:, None], mean, std, yaw) * std[:, None] + mean[:, None]
    for row in range(2):
        expected = se2_relative(np.array([0.0, 0.0, float(yaw[row])]), raw[row, :, S["base_pose"]].numpy())
        np.testing.assert_allclose(got[row, :, S["base_pose"]].numpy(), expected, atol=1e-9)
    others = [i for i in range(width) if i not in range(S["base_pose"].start, S["base_pose"].stop)]
    torch.testing.assert_close(got[..., others], raw[..., others])


def test_only_navigating_human_samples_are_turned_and_only_in_training(tiny_dataset):
    root, _ = tiny_dataset
    config = tiny_config(transfer_inputs="shared", transfer_ego_yaw_rad=0.3, dropout=0.0)  # no other randomness
    policy, pre, _, dataset = make_all(root, config)
    # Human frames labelled manipulation (2) and navigation (20, 25) at t, robot frames (phase invalid).
    batch = pre(collate(dataset, [2, 20, 25, N_FRAMES + 2, N_FRAMES + 9]))
    navigating = torch.tensor([False, True, True, False, False])
    assert (batch[schema.OBS_EMBODIMENT].flatten().long() == HUMAN).tolist() == [True] * 3 + [False] * 2
    assert (batch[schema.ACTION][:, 0, S["phase"].start] > 0.5).tolist()[:3] == navigating.tolist()[:3]

    def nav_loss() -> torch.Tensor:
        return policy.per_head_losses(copy.deepcopy(batch))[0]["nav"]

    policy.train()
    turned = nav_loss()
    policy.eval()
    straight = nav_loss()
    assert (turned[navigating] - straight[navigating]).abs().min() > 1e-3
    torch.testing.assert_close(turned[~navigating], straight[~navigating])


def test_the_navigation_pass_reads_the_centre_whatever_the_edges_show(tiny_dataset):
    root, _ = tiny_dataset
    policy, pre, _, dataset = make_all(root, tiny_config(transfer_inputs="shared", transfer_ego_yaw_rad=0.3))
    policy.eval()
    batch = pre(collate(dataset, [2, N_FRAMES + 2]))
    size = policy.config.image_size
    margin = math.ceil(yaw_shift_pixels(torch.tensor(0.3), size, 90.0))  # 5 of 32 columns
    edited = copy.deepcopy(batch)
    ego = edited[schema.OBS_IMAGE_EGO]
    assert ego.shape[-1] == 2 * size  # the tiny images are resized 2:1 to image_size
    ego[..., : 2 * margin - 2] = torch.rand_like(ego[..., : 2 * margin - 2])  # clear of the resize's antialiasing
    ego[..., -(2 * margin - 2) :] = 0.0
    before, after = policy.head_outputs(batch), policy.head_outputs(edited)
    for head in ("nav", "phase"):
        torch.testing.assert_close(after[head], before[head])
    assert not torch.allclose(after["joints"], before["joints"])


def test_the_turn_needs_the_shared_pass_and_stays_inside_the_view() -> None:
    with pytest.raises(ValueError, match="need.* transfer_inputs=shared"):
        EmmaConfig(transfer_ego_yaw_rad=0.2)
    with pytest.raises(ValueError, match=r"transfer_ego_yaw_rad must be in \[0, ego_fov_deg / 2\)"):
        EmmaConfig(transfer_inputs="shared", transfer_ego_yaw_rad=0.8)
